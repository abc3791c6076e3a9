"""Find and load recipe YAML files (``recipes/<name>.yaml`` or ``recipes/presets/<name>.yaml``).

A recipe may start from another with ``base: <name>``; its keys are merged over the base's
(mappings merge key by key, everything else is replaced). Presets (``cpu``, ``paper``) are
recipes like any other: their values live in YAML only. Loading splits the merged mapping in
two and applies the dotted ``key=value`` overrides to each::

    recipe mapping --+-- baseline_dp: ...  -> DiffusionPolicyConfig   (baseline_dp.* overrides)
                     +-- everything else   -> RecipeConfig            (all other overrides)
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from motif_rl.config.diffusion_policy import DiffusionPolicyConfig
from motif_rl.config.overrides import (
    ConfigError,
    apply_overrides,
    deep_merge,
    from_dict,
    yaml_problem,
)
from motif_rl.config.recipe import RecipeConfig

DP_SECTION = "baseline_dp"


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
    available = ", ".join(list_recipes()) or "(none)"
    raise ConfigError(f"no recipe named {name!r} under {root}; available: {available}")


def read_recipe_dict(name: str, _seen: tuple[str, ...] = ()) -> dict[str, Any]:
    """The merged mapping of recipe ``name`` (its ``base`` chain resolved)."""
    path = find_recipe(name)
    if str(path) in _seen:
        raise ConfigError(f"recipe base chain loops: {' -> '.join(_seen + (str(path),))}")
    try:
        with open(path) as fh:
            data = yaml.safe_load(fh) or {}
    except yaml.YAMLError as err:
        raise ConfigError(
            f"recipe {path}: YAML syntax error at {yaml_problem(err)}; fix the file (keys are "
            "'name: value', lists '[a, b]', indentation with spaces)"
        ) from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"recipe {path}: cannot read it ({err})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"recipe {path} must be a YAML mapping")
    base = data.pop("base", None)
    if base is not None:
        data = deep_merge(read_recipe_dict(str(base), _seen + (str(path),)), data)
    return data


@dataclass
class _DPSection:  # dotted overrides and errors name the full "baseline_dp.x.y" keys
    baseline_dp: DiffusionPolicyConfig = field(default_factory=DiffusionPolicyConfig)


def _split_words(words) -> tuple[list[str], list[str]]:
    dp = [w for w in words if w.startswith(DP_SECTION + ".")]
    return [w for w in words if w not in dp], dp


def load_recipe_sections(
    name: str, overrides: list[str] | tuple[str, ...] = ()
) -> tuple[RecipeConfig, DiffusionPolicyConfig]:
    """``(RecipeConfig, DiffusionPolicyConfig)`` of recipe ``name``, each with its overrides
    applied."""
    data = read_recipe_dict(name)
    data.setdefault("name", Path(find_recipe(name)).stem)
    dp_data = data.pop(DP_SECTION, None) or {}
    words, dp_words = _split_words(overrides)
    try:
        cfg = from_dict(RecipeConfig, data)
        dp = from_dict(_DPSection, {DP_SECTION: dp_data})
    except ConfigError as err:
        raise ConfigError(f"recipe {name!r}: {err}") from None
    return apply_overrides(cfg, words), apply_overrides(dp, dp_words).baseline_dp


def load_recipe(name: str, overrides: list[str] | tuple[str, ...] = ()) -> RecipeConfig:
    """Recipe ``name`` as a validated ``RecipeConfig``, with dotted ``key=value`` overrides
    applied."""
    words, dp_words = _split_words(overrides)
    if dp_words:
        raise ConfigError(
            f"{', '.join(dp_words)}: baseline_dp.* settings are for the Diffusion Policy baseline "
            "(`motif-rl train baseline-dp` or a recipe with run.method=diffusion-policy)"
        )
    return load_recipe_sections(name, words)[0]


def load_run_recipe(
    name: str, overrides: list[str] | tuple[str, ...] = ()
) -> tuple[RecipeConfig, DiffusionPolicyConfig | None]:
    """``(RecipeConfig, DiffusionPolicyConfig | None)`` for ``motif-rl run``.

    The second item is the DP baseline's config when ``run.method=diffusion-policy``, else None
    (``baseline_dp.*`` overrides are then an error: nothing would use them).
    """
    cfg, dp = load_recipe_sections(name, overrides)
    if cfg.run.method == "diffusion-policy":
        return cfg, dp
    if _split_words(overrides)[1]:
        raise ConfigError(
            f"recipe {name!r}: baseline_dp.* settings only apply to run.method=diffusion-policy "
            f"(this recipe trains run.method={cfg.run.method})"
        )
    return cfg, None
