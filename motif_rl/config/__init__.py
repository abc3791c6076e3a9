"""Typed run configuration: dataclasses, recipe YAML loading, dotted overrides.

Names load lazily: stage configs import ``motif_rl.config.train`` while the recipe
schema imports them, so importing this package must not import the schema eagerly.
"""

from importlib import import_module

_EXPORTS = {
    "ConfigError": "overrides",
    "apply_overrides": "overrides",
    "from_dict": "overrides",
    "parse_overrides": "overrides",
    "to_dict": "overrides",
    "valid_keys": "overrides",
    "find_recipe": "recipes",
    "list_recipes": "recipes",
    "load_recipe": "recipes",
    "recipes_dir": "recipes",
    "DataConfig": "schema",
    "RecipeConfig": "schema",
    "TokenizerLossConfig": "schema",
    "TokenizerModelConfig": "schema",
    "TokenizerStageConfig": "schema",
    "TrainConfig": "train",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f"motif_rl.config.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'motif_rl.config' has no attribute {name!r}")
