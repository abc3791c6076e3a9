"""Recipe loading for Stage II: the shared ``RecipeConfig`` + the ``predictor:`` section.

Until ``RecipeConfig`` carries a ``predictor`` field, the section is read here: the preset
of the recipe's ``base:`` chain (``cpu`` or ``paper``, see ``config.PRESETS``) gives its
defaults, the recipe's own ``predictor:`` mapping is merged over them, then ``predictor.*``
overrides apply. Every other key goes to ``RecipeConfig`` as usual.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from motif_rl.config.overrides import ConfigError, apply_overrides, from_dict
from motif_rl.config.recipes import _merge, find_recipe, read_recipe_dict
from motif_rl.config.schema import RecipeConfig
from motif_rl.predictor.config import PRESETS, PredictorStageConfig


@dataclass
class _PredictorOnly:  # lets dotted overrides and errors use the full "predictor.x.y" names
    predictor: PredictorStageConfig = field(default_factory=PredictorStageConfig)  # Stage II


def preset_of(name: str) -> str:
    """The first of ``PRESETS`` met walking recipe ``name``'s ``base:`` chain (default "paper")."""
    seen = set()
    while name and name not in seen:
        seen.add(name)
        if Path(name).stem in PRESETS:
            return Path(name).stem
        with open(find_recipe(name)) as fh:
            name = (yaml.safe_load(fh) or {}).get("base")
    return "paper"


def load_predictor_recipe(
    name: str, overrides: list[str] | tuple[str, ...] = ()
) -> tuple[RecipeConfig, PredictorStageConfig]:
    """(recipe config, predictor section) of recipe ``name`` with dotted overrides applied."""
    if "predictor" in {
        f.name for f in dataclasses.fields(RecipeConfig)
    }:  # wired into the shared schema
        from motif_rl.config.recipes import load_recipe

        cfg = load_recipe(name, overrides)
        return cfg, cfg.predictor
    data = read_recipe_dict(name)
    data.setdefault("name", Path(find_recipe(name)).stem)
    section = _merge(PRESETS[preset_of(name)], data.pop("predictor", None) or {})
    try:
        cfg = from_dict(RecipeConfig, data)
        wrap = from_dict(_PredictorOnly, {"predictor": section})
    except ConfigError as err:
        raise ConfigError(f"recipe {name!r}: {err}") from None
    mine = [w for w in overrides if w.startswith("predictor.")]
    cfg = apply_overrides(cfg, [w for w in overrides if not w.startswith("predictor.")])
    return cfg, apply_overrides(wrap, mine).predictor
