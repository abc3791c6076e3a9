"""Settings added after stages were trained, at the value that reproduces those stages.

A new config field whose default keeps the old behaviour must not orphan what was trained before
it: at that value it is left out of every stage hash (``motif_rl.recipes.stages``) and of the run
folder's hash (``motif_rl.recipes.pipeline.run_dir_for``), and a checkpoint whose config lacks it
resumes as if it held that value (``motif_rl.train.resume``).
Any other value is an ordinary setting (hashed, compared on resume).

    NEUTRAL_DEFAULTS = {dotted key of the recipe-level config dict: neutral value}
"""

from __future__ import annotations

import copy
from typing import Any

from motif_rl.config.overrides import dotted_parent

NEUTRAL_DEFAULTS: dict[str, Any] = {
    # Stage III EMA of the weights (session 11): off, and its schedule, = the stages before it
    "policy.ema": False,
    "policy.ema_power": 0.75,
    "policy.ema_max_decay": 0.9999,
    # the policy's own image encoder (session 12), used only when policy.model.context names
    # "images": its defaults
    "policy.model.image_cameras": ["rgb_base", "rgb_wrist"],
    "policy.model.image_size": 64,
    "policy.model.image_channels": 32,
    "policy.model.image_init": "stage2",
    "policy.model.image_shift": 0,
    # which weights act (a test-time setting, so only the run folder's hash sees it): auto = the
    # raw weights of a policy trained without an EMA, as before
    "policy.actor.weights": "auto",
}


def without_neutral(config: dict) -> dict:
    """A deep copy of ``config`` without the keys that hold their neutral value."""
    out = copy.deepcopy(config)
    for dotted, value in NEUTRAL_DEFAULTS.items():
        node, name = dotted_parent(out, dotted)
        if node is not None and name in node and node[name] == value:
            del node[name]
    return out


def with_neutral(config: dict) -> dict:
    """A deep copy of ``config`` with every missing neutral key (whose section exists) set to its
    neutral value: an older checkpoint's config as the current code would write it."""
    out = copy.deepcopy(config)
    for dotted, value in NEUTRAL_DEFAULTS.items():
        node, name = dotted_parent(out, dotted)
        if node is not None and name not in node:
            node[name] = value
    return out
