"""Typed run configuration: dataclasses, recipe YAML loading, dotted overrides."""

from motif_rl.config.overrides import (
    ConfigError,
    apply_overrides,
    from_dict,
    parse_overrides,
    to_dict,
    valid_keys,
)
from motif_rl.config.recipes import find_recipe, list_recipes, load_recipe, recipes_dir
from motif_rl.config.schema import (
    DataConfig,
    RecipeConfig,
    TokenizerLossConfig,
    TokenizerModelConfig,
    TokenizerStageConfig,
    TrainConfig,
)

__all__ = [
    "ConfigError",
    "DataConfig",
    "RecipeConfig",
    "TokenizerLossConfig",
    "TokenizerModelConfig",
    "TokenizerStageConfig",
    "TrainConfig",
    "apply_overrides",
    "find_recipe",
    "from_dict",
    "list_recipes",
    "load_recipe",
    "parse_overrides",
    "recipes_dir",
    "to_dict",
    "valid_keys",
]
