"""Find and load recipe YAML files (``recipes/<name>.yaml`` or ``recipes/presets/<name>.yaml``).

A recipe may start from another with ``base: <name>``; its keys are merged over the base's
(mappings merge key by key, everything else is replaced).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from motif_rl.config.overrides import ConfigError, apply_overrides, from_dict
from motif_rl.config.schema import RecipeConfig


def recipes_dir() -> Path:
    """The recipes folder: ``$MOTIF_RECIPES_DIR`` or ``<repo>/recipes``."""
    env = os.environ.get("MOTIF_RECIPES_DIR")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "recipes"


def list_recipes() -> list[str]:
    """Names that ``load_recipe`` accepts (top-level recipes, then presets)."""
    root = recipes_dir()
    top = sorted(p.stem for p in root.glob("*.yaml"))
    presets = sorted(p.stem for p in (root / "presets").glob("*.yaml"))
    return top + [p for p in presets if p not in top]


def find_recipe(name: str) -> Path:
    """Path of recipe ``name`` (a name, or a path to a .yaml file)."""
    path = Path(name)
    if path.suffix in (".yaml", ".yml") and path.exists():
        return path
    root = recipes_dir()
    for candidate in (root / f"{name}.yaml", root / "presets" / f"{name}.yaml", root / f"{name}"):
        if candidate.is_file():
            return candidate
    raise ConfigError(
        f"no recipe named {name!r} under {root}; available: {', '.join(list_recipes()) or '(none)'}"
    )


def _merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in top.items():
        out[key] = (
            _merge(out[key], value)
            if isinstance(value, dict) and isinstance(out.get(key), dict)
            else value
        )
    return out


def read_recipe_dict(name: str, _seen: tuple[str, ...] = ()) -> dict[str, Any]:
    """The merged mapping of recipe ``name`` (its ``base`` chain resolved)."""
    path = find_recipe(name)
    if str(path) in _seen:
        raise ConfigError(f"recipe base chain loops: {' -> '.join(_seen + (str(path),))}")
    with open(path) as fh:
        data = yaml.safe_load(fh) or {}
    if not isinstance(data, dict):
        raise ConfigError(f"recipe {path} must be a YAML mapping")
    base = data.pop("base", None)
    if base is not None:
        data = _merge(read_recipe_dict(str(base), _seen + (str(path),)), data)
    return data


def load_recipe(name: str, overrides: list[str] | tuple[str, ...] = ()) -> RecipeConfig:
    """Recipe ``name`` as a validated ``RecipeConfig``, with dotted ``key=value`` overrides applied."""
    data = read_recipe_dict(name)
    data.setdefault("name", Path(find_recipe(name)).stem)
    try:
        cfg = from_dict(RecipeConfig, data)
    except ConfigError as err:
        raise ConfigError(f"recipe {name!r}: {err}") from None
    return apply_overrides(cfg, overrides)
