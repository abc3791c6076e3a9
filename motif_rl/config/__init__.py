"""Every config dataclass of the project, the recipe loader and dotted overrides (the ground layer).

- ``recipe``: ``RecipeConfig`` (name, seed, device + one section per stage);
- ``data`` / ``tokenizer`` / ``predictor`` / ``policy`` / ``run``: its sections;
- ``diffusion_policy``: the DP baseline's ``baseline_dp:`` section;
- ``residual``: ``ResidualConfig``, one residual RL run;
- ``train``: ``TrainConfig``, the optimisation block every stage shares;
- ``loader``: find / read / load recipes (``base:`` chains, presets in YAML);
- ``overrides``: dict <-> dataclass conversion, dotted ``key=value`` overrides, ``deep_merge``;
- ``validate``: the ``check`` every ``__post_init__`` uses.

Imports nothing of motif-rl above ``keys``.
"""

from motif_rl.config.data import DataConfig
from motif_rl.config.diffusion_policy import DiffusionPolicyConfig
from motif_rl.config.loader import (
    find_recipe,
    list_recipes,
    load_recipe,
    load_recipe_sections,
    load_run_recipe,
    read_recipe_dict,
    recipes_dir,
)
from motif_rl.config.overrides import (
    ConfigError,
    apply_overrides,
    deep_merge,
    from_dict,
    parse_overrides,
    to_dict,
    valid_keys,
)
from motif_rl.config.policy import PolicyStageConfig
from motif_rl.config.predictor import PredictorStageConfig
from motif_rl.config.recipe import RecipeConfig
from motif_rl.config.residual import ResidualConfig
from motif_rl.config.run import RunConfig
from motif_rl.config.tokenizer import (
    TokenizerLossConfig,
    TokenizerModelConfig,
    TokenizerStageConfig,
)
from motif_rl.config.train import TrainConfig

__all__ = [
    "ConfigError",
    "DataConfig",
    "DiffusionPolicyConfig",
    "PolicyStageConfig",
    "PredictorStageConfig",
    "RecipeConfig",
    "ResidualConfig",
    "RunConfig",
    "TokenizerLossConfig",
    "TokenizerModelConfig",
    "TokenizerStageConfig",
    "TrainConfig",
    "apply_overrides",
    "deep_merge",
    "find_recipe",
    "from_dict",
    "list_recipes",
    "load_recipe",
    "load_recipe_sections",
    "load_run_recipe",
    "parse_overrides",
    "read_recipe_dict",
    "recipes_dir",
    "to_dict",
    "valid_keys",
]
