"""Load a recipe for ``motif-rl run``: the ``RecipeConfig`` plus, for ``run.method=diffusion-policy``,
the baseline's ``baseline_dp:`` section.

``RecipeConfig`` has no ``baseline_dp`` field (the DP config lives with the baseline, in
``motif_rl.baselines``), so the section is read here, as ``motif-rl train baseline-dp`` does: the
recipe's ``baseline_dp:`` mapping (if any) merged over the preset its ``base:`` chain starts from
(``cpu`` -> ``cpu_dp_config()``, else the DP defaults), then ``baseline_dp.*`` overrides. Every
other key goes to ``RecipeConfig`` as usual.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from motif_rl.config.overrides import ConfigError, apply_overrides, from_dict, to_dict
from motif_rl.config.schema import RecipeConfig

DP_SECTION = "baseline_dp"


def _merge(base: dict, top: dict) -> dict:
    out = dict(base)
    for k, v in top.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_run_recipe(name: str, overrides: list[str] | tuple[str, ...] = ()):
    """``(RecipeConfig, DiffusionPolicyConfig | None)`` of recipe ``name`` with ``key=value`` overrides.

    The second item is the DP baseline's config when ``run.method=diffusion-policy``, else None
    (``baseline_dp.*`` overrides are then an error: nothing would use them).
    """
    from motif_rl.config.recipes import find_recipe, read_recipe_dict

    dp_words = [w[len(DP_SECTION) + 1 :] for w in overrides if w.startswith(DP_SECTION + ".")]
    other_words = [w for w in overrides if not w.startswith(DP_SECTION + ".")]
    data = read_recipe_dict(name)
    data.setdefault("name", Path(find_recipe(name)).stem)
    wired = any(f.name == DP_SECTION for f in dataclasses.fields(RecipeConfig))
    section = {} if wired else (data.pop(DP_SECTION, None) or {})
    try:
        cfg = from_dict(RecipeConfig, data)
    except ConfigError as err:
        raise ConfigError(f"recipe {name!r}: {err}") from None
    cfg = apply_overrides(cfg, other_words)
    if cfg.run.method != "diffusion-policy":
        if dp_words or section:
            raise ConfigError(
                f"recipe {name!r}: baseline_dp.* settings only apply to run.method=diffusion-policy (this recipe trains run.method={cfg.run.method})"
            )
        return cfg, None
    if wired:  # RecipeConfig carries the section itself
        return cfg, apply_overrides(getattr(cfg, DP_SECTION), dp_words)
    from motif_rl.baselines.diffusion_policy import DiffusionPolicyConfig, cpu_dp_config
    from motif_rl.policy.recipe import _preset_of

    base = cpu_dp_config() if _preset_of(name) == "cpu" else DiffusionPolicyConfig()
    try:
        dp = from_dict(
            DiffusionPolicyConfig, _merge(to_dict(base), section), prefix=DP_SECTION + "."
        )
    except ConfigError as err:
        raise ConfigError(f"recipe {name!r}: {err}") from None
    return cfg, apply_overrides(dp, dp_words)
