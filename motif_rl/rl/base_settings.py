"""The test-time settings a residual run rolls its base policy out with (``base_test_time``).

    motif-rl residual --policy CKPT ... policy.actor.n_action_steps=12
      -> ResidualConfig.base_test_time = ["policy.actor.n_action_steps=12"]   (KEY=VALUE words)
      -> {"policy.actor.n_action_steps": 12}      (typed, sorted; checked against CKPT)
      -> load_policy(CKPT, robot, env, test_time=...) in every training env, check_base_policy
         and the "before" evaluation; part of a resume's identity; recorded in the refined
         policy's manifest (its loader re-loads the base with them) and in report.json

The words are ``motif-rl eval``'s KEY=VALUE words for its ``--policy``, parsed and checked by
``motif_rl.eval.policies.resolve_test_time`` (the keys a checkpoint of that stage takes, e.g.
``motif_rl.policy.rollout_settings`` for a MOTIF policy); on the ``motif-rl residual`` command
line they are the words starting with :data:`BASE_WORD_PREFIXES` (:func:`split_base_words`).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from motif_rl.config.overrides import ConfigError
from motif_rl.config.residual import ResidualConfig

# override words with these prefixes are test-time settings of the base policy: a MOTIF
# policy's (policy.*) and the Diffusion Policy baseline's (baseline_dp.*); no ResidualConfig
# key starts with them (``policy`` is a string field)
BASE_WORD_PREFIXES = ("policy.", "baseline_dp.")


def split_base_words(words: Iterable[str]) -> tuple[list[str], list[str]]:
    """``(config overrides, base settings)`` of a ``motif-rl residual`` command line, in order."""
    words = list(words)
    base = [w for w in words if w.partition("=")[0].strip().startswith(BASE_WORD_PREFIXES)]
    return [w for w in words if w not in base], base


def resolve_base_settings(cfg: ResidualConfig) -> dict[str, Any]:
    """``cfg.base_test_time`` typed and sorted (``{"policy.actor.n_action_steps": 12}``),
    checked against the base checkpoint (its stage's keys, its action horizon bounding
    ``n_action_steps``) without loading its weights; ``{}`` without words. ConfigError for a
    key that is not a test-time setting of the base (naming the allowed keys), a bad value (its
    valid range), or a base whose loader takes none (``hold``, a residual: naming the
    checkpoints that do)."""
    from motif_rl.eval.policies import PolicyError, resolve_test_time

    if not cfg.base_test_time:
        return {}
    try:
        return resolve_test_time(cfg.policy, cfg.base_test_time)
    except (PolicyError, ConfigError) as err:
        raise ConfigError(f"base_test_time: {err}") from None
