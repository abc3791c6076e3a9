"""Whole recipes end to end.

- ``loader``: ``load_run_recipe(name, overrides)`` -> (RecipeConfig, DP baseline config or None);
- ``pipeline``: ``RecipeRun`` (``motif-rl run``: demos -> [render] -> I -> II -> III | DP -> eval), ``run_dir_for``;
- ``stages``: content-addressed stage folders ``<runs>/_stages/<stage>/<hash>`` shared between recipes;
- ``rgb``: the render step for vision recipes; ``oracle``: the gt-motif evaluation oracle;
- ``sweep``: ``motif-rl sweep`` (recipes x K, one comparison report); ``cli``: the two commands.

See docs/recipes.md.
"""
