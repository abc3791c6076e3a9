"""Recipes for Stage III: the ``policy:`` section next to the rest of a recipe.

Until ``RecipeConfig`` carries a ``policy`` field, the section is read here: the recipe's
YAML ``policy:`` mapping (if any) is merged over the preset its ``base:`` chain starts from
(``cpu`` -> :func:`cpu_policy_config`, otherwise the paper's values), and ``policy.*``
overrides are applied to it; every other override goes to ``RecipeConfig`` as usual.
"""

from __future__ import annotations

import dataclasses

from motif_rl.config.overrides import ConfigError, apply_overrides, from_dict, to_dict
from motif_rl.config.schema import RecipeConfig
from motif_rl.policy.config import PRESETS, PolicyStageConfig


def _preset_of(name: str, _depth: int = 0) -> str:
    """``cpu`` or ``paper``: the first preset met along recipe ``name``'s ``base:`` chain."""
    from pathlib import Path

    import yaml

    from motif_rl.config.recipes import find_recipe

    path = find_recipe(name)
    if Path(path).stem in PRESETS:
        return Path(path).stem
    with open(path) as fh:
        base = (yaml.safe_load(fh) or {}).get("base")
    if base is None or _depth > 16:
        return "paper"
    return _preset_of(str(base), _depth + 1)


def _merge(base: dict, top: dict) -> dict:
    out = dict(base)
    for k, v in top.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_policy_recipe(
    name: str, overrides: list[str] | tuple[str, ...] = ()
) -> tuple[RecipeConfig, PolicyStageConfig]:
    """(recipe config, policy section) for ``motif-rl train policy --recipe NAME key=value ...``."""
    from motif_rl.config.recipes import load_recipe, read_recipe_dict

    has_field = any(f.name == "policy" for f in dataclasses.fields(RecipeConfig))
    policy_words = [w for w in overrides if w.startswith("policy.")]
    other_words = [w for w in overrides if not w.startswith("policy.")]
    if has_field:  # the section is wired into RecipeConfig: nothing special to do
        cfg = load_recipe(name, overrides)
        return cfg, cfg.policy
    data = read_recipe_dict(name)
    section = data.pop("policy", None) or {}
    base = to_dict(PRESETS[_preset_of(name)]())
    try:
        policy = from_dict(PolicyStageConfig, _merge(base, section), prefix="policy.")
    except ConfigError as err:
        raise ConfigError(f"recipe {name!r}: {err}") from None
    policy = apply_overrides(policy, [w[len("policy.") :] for w in policy_words])
    # RecipeConfig rejects unknown sections: load the rest from a recipe dict without `policy:`
    import tempfile
    from pathlib import Path

    import yaml

    if section:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{Path(name).stem}.yaml"
            path.write_text(yaml.safe_dump(data))
            cfg = load_recipe(str(path), other_words)
    else:
        cfg = load_recipe(name, other_words)
    return cfg, policy
