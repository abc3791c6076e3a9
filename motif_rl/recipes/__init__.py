"""Whole recipes end to end.

- ``pipeline``: ``RecipeRun`` (``motif-rl run``: demos -> [render] -> I -> II -> III | DP -> eval),
  ``run_dir_for``;
- ``stages``: content-addressed stage folders ``<runs>/_stages/<stage>/<hash>`` shared between
  recipes;
- ``rgb``: the render step for vision recipes;
- ``sweep``: ``motif-rl sweep`` (recipes x K, one comparison report); ``cli``: the two commands.

Recipes are loaded by ``motif_rl.config.loader.load_run_recipe(name, overrides)`` -> (RecipeConfig,
DP baseline config or None); the gt-motif evaluation oracle is ``motif_rl.policy.oracle``.

See docs/recipes.md.
"""
