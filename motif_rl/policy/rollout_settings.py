"""Test-time settings of a MOTIF policy: the rollout knobs that may change without retraining.

    key                            loader keyword    valid values
    policy.actor.n_action_steps    n_action_steps    1 .. H_a (the checkpoint's action horizon)
    policy.actor.noise_seed        noise_seed        an integer >= 0 (the fixed initial noise of
                                                     DETERMINISTIC rollouts)
    policy.flow.inference_steps    inference_steps   >= 1 (ODE steps from noise to actions)
    policy.flow.integrator         integrator        euler | rk4

Every other ``policy.*`` key shapes or trains the weights (model sizes, ``motif``, the flow's
training-time distribution and ``num_buckets``): refused. ``motif-rl eval ... KEY=VALUE`` reads
the dotted keys (:func:`parse_rollout_settings`); ``load_actor`` and the gt-motif oracle's
loader take the keywords and apply them with :func:`with_rollout_settings`.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Iterable, Mapping
from typing import Any

from motif_rl.config.overrides import ConfigError, coerce, parse_overrides, valid_keys
from motif_rl.config.policy import ActorConfig, FlowConfig, PolicyStageConfig

# dotted config key -> the loader keyword it is passed as
ROLLOUT_KEYS: dict[str, str] = {
    "policy.actor.n_action_steps": "n_action_steps",
    "policy.actor.noise_seed": "noise_seed",
    "policy.flow.inference_steps": "inference_steps",
    "policy.flow.integrator": "integrator",
}
_SECTIONS = {"actor": ActorConfig, "flow": FlowConfig}


def allowed_keys_text() -> str:
    """The allowed keys, for error messages."""
    return ", ".join(ROLLOUT_KEYS)


def check_rollout_key(key: str) -> None:
    """ConfigError unless ``key`` is a test-time setting (naming the allowed keys)."""
    if key in ROLLOUT_KEYS:
        return
    why = (
        "it is fixed by training (retrain the policy to change it)"
        if key in valid_keys(PolicyStageConfig, "policy.")
        else "unknown key"
    )
    raise ConfigError(
        f"{key} is not a test-time setting ({why}); allowed keys: {allowed_keys_text()}"
    )


def _typed(key: str, value: Any) -> Any:
    _, section, name = key.split(".")
    return coerce(value, typing.get_type_hints(_SECTIONS[section])[name], key)


def parse_rollout_settings(words: Iterable[str]) -> dict[str, Any]:
    """``["policy.flow.inference_steps=8", ...]`` -> ``{"policy.flow.inference_steps": 8}``
    (typed, sorted by key); ConfigError for a word that is not ``key=value``, a key that is not a
    test-time setting, a value of the wrong type or a key given twice with different values.
    Ranges that depend on the checkpoint (H_a) are checked by :func:`with_rollout_settings`."""
    settings: dict[str, Any] = {}
    for key, raw in parse_overrides(list(words)):
        check_rollout_key(key)
        value = _typed(key, raw)
        if key in settings and settings[key] != value:
            raise ConfigError(f"{key} is given twice ({settings[key]!r} and {value!r})")
        settings[key] = value
    return dict(sorted(settings.items()))


def check_rollout_settings(settings: Mapping[str, Any] | None) -> dict[str, Any]:
    """``{dotted key: value}`` typed and sorted by key (``"4"`` -> ``4``); ConfigError for a key
    that is not a test-time setting or a value of the wrong type."""
    out = {}
    for key, value in (settings or {}).items():
        check_rollout_key(key)
        out[key] = _typed(key, value)
    return dict(sorted(out.items()))


def rollout_kwargs(settings: Mapping[str, Any] | None) -> dict[str, Any]:
    """Dotted settings -> the loader keywords (``{"n_action_steps": 4, ...}``)."""
    return {ROLLOUT_KEYS[k]: v for k, v in check_rollout_settings(settings).items()}


def with_rollout_settings(
    pcfg: PolicyStageConfig,
    action_horizon: int,
    *,
    n_action_steps: int | None = None,
    noise_seed: int | None = None,
    inference_steps: int | None = None,
    integrator: str | None = None,
) -> PolicyStageConfig:
    """A copy of a checkpoint's ``policy`` config with the given settings (None: the
    checkpoint's), validated: ConfigError naming the key and its valid values."""
    given = {
        "policy.actor.n_action_steps": n_action_steps,
        "policy.actor.noise_seed": noise_seed,
        "policy.flow.inference_steps": inference_steps,
        "policy.flow.integrator": integrator,
    }
    values = {k: _typed(k, v) for k, v in given.items() if v is not None}
    steps = values.get("policy.actor.n_action_steps")
    if steps is not None and not 1 <= steps <= action_horizon:
        raise ConfigError(
            f"policy.actor.n_action_steps={steps} is out of range: it must be in "
            f"[1, H_a={action_horizon}] (the checkpoint's action horizon)"
        )
    seed = values.get("policy.actor.noise_seed")
    if seed is not None and seed < 0:
        raise ConfigError(f"policy.actor.noise_seed={seed} is out of range: it must be >= 0")
    sections = {}
    for section in _SECTIONS:
        changes = {k.rsplit(".", 1)[1]: v for k, v in values.items() if k.split(".")[1] == section}
        try:  # re-runs the section's __post_init__ checks (names the key and its values)
            sections[section] = dataclasses.replace(getattr(pcfg, section), **changes)
        except ValueError as err:
            raise ConfigError(str(err)) from None
    return dataclasses.replace(pcfg, **sections)
