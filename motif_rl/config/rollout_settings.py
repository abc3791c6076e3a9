"""A family of test-time settings: the dotted config keys of one stage that may change without
retraining, each passed to its checkpoint's loader as a keyword.

    s = RolloutSettings(PolicyStageConfig, "policy", {"policy.flow.integrator": "integrator"},
                        of="", retrain="the policy")
    s.parse(["policy.flow.integrator=rk4"])   -> {"policy.flow.integrator": "rk4"}  typed, sorted
    s.kwargs({"policy.flow.integrator": "rk4"}) -> {"integrator": "rk4"}     the loader's keywords
    s.given(integrator="rk4")                 -> {"policy.flow.integrator": "rk4"}  and back
    s.replace(pcfg, {"policy.flow.integrator": "rk4"}) -> a copy of pcfg with it, re-validated
    s.values(pcfg)                            -> {"policy.flow.integrator": "euler"}  pcfg's own

Each family's own module holds its table and its range checks (which depend on the checkpoint):
``motif_rl.policy.rollout_settings`` (``policy.*``), ``motif_rl.baselines.rollout_settings``
(``baseline_dp.*``).
"""

from __future__ import annotations

import copy
import dataclasses
import typing
from collections.abc import Iterable, Mapping
from typing import Any

from motif_rl.config.overrides import ConfigError, coerce, parse_overrides, valid_keys


@dataclasses.dataclass(frozen=True)
class RolloutSettings:
    """The test-time keys of one stage config and how they are checked, typed and applied."""

    # the stage's config dataclass (PolicyStageConfig, DiffusionPolicyConfig): types every key
    config: type
    # its section in a recipe / config.json ("policy", "baseline_dp"): every key starts with it
    section: str
    # dotted config key -> the loader keyword it is passed as, in the order of error messages
    keys: Mapping[str, str]
    # what the keys are settings of, in "KEY is not a test-time setting of ..." ("": unsaid)
    of: str
    # what to retrain to change a key fixed by training ("the policy", "the baseline")
    retrain: str

    def __post_init__(self) -> None:
        if not dataclasses.is_dataclass(self.config):
            raise ValueError(f"config must be a config dataclass, got {self.config!r}")
        known = set(valid_keys(self.config, f"{self.section}."))
        unknown = [k for k in self.keys if k not in known]
        if unknown:
            raise ValueError(f"test-time keys {unknown} are not keys of {self.config.__name__}")
        if len(set(self.keys.values())) != len(self.keys):
            raise ValueError(f"two test-time keys share a loader keyword: {dict(self.keys)}")

    def allowed_keys_text(self) -> str:
        """The allowed keys, for error messages."""
        return ", ".join(self.keys)

    def check_key(self, key: str) -> None:
        """ConfigError unless ``key`` is a test-time setting (naming the allowed keys)."""
        if key in self.keys:
            return
        why = (
            f"it is fixed by training (retrain {self.retrain} to change it)"
            if key in valid_keys(self.config, f"{self.section}.")
            else "unknown key"
        )
        of = f" of {self.of}" if self.of else ""
        raise ConfigError(
            f"{key} is not a test-time setting{of} ({why}); allowed keys: "
            f"{self.allowed_keys_text()}"
        )

    def typed(self, key: str, value: Any) -> Any:
        """``value`` of the test-time ``key`` as its config field's type (``"4"`` -> ``4``)."""
        cls = self.config
        *sections, name = key.split(".")[1:]
        for part in sections:
            cls = typing.get_type_hints(cls)[part]
        return coerce(value, typing.get_type_hints(cls)[name], key)

    def parse(self, words: Iterable[str]) -> dict[str, Any]:
        """``["KEY=VALUE", ...]`` -> ``{KEY: value}`` (typed, sorted by key); ConfigError for a
        word that is not ``key=value``, a key that is not a test-time setting, a value of the
        wrong type or a key given twice with different values. Ranges that depend on the
        checkpoint are its module's ``with_rollout_settings``."""
        settings: dict[str, Any] = {}
        for key, raw in parse_overrides(list(words)):
            self.check_key(key)
            value = self.typed(key, raw)
            if key in settings and settings[key] != value:
                raise ConfigError(f"{key} is given twice ({settings[key]!r} and {value!r})")
            settings[key] = value
        return dict(sorted(settings.items()))

    def check(self, settings: Mapping[str, Any] | None) -> dict[str, Any]:
        """``{dotted key: value}`` typed and sorted by key (``"4"`` -> ``4``); ConfigError for a
        key that is not a test-time setting or a value of the wrong type."""
        out = {}
        for key, value in (settings or {}).items():
            self.check_key(key)
            out[key] = self.typed(key, value)
        return dict(sorted(out.items()))

    def kwargs(self, settings: Mapping[str, Any] | None) -> dict[str, Any]:
        """Dotted settings -> the loader keywords (``{"n_action_steps": 4, ...}``)."""
        return {self.keys[k]: v for k, v in self.check(settings).items()}

    def given(self, **keywords: Any) -> dict[str, Any]:
        """Loader keywords -> the dotted settings of those not None, typed (the inverse of
        :meth:`kwargs`; ``n_action_steps=4`` -> ``{"policy.actor.n_action_steps": 4}``)."""
        dotted = {word: key for key, word in self.keys.items()}
        return {dotted[w]: self.typed(dotted[w], v) for w, v in keywords.items() if v is not None}

    def values(self, cfg) -> dict[str, Any]:
        """The test-time values of the stage config ``cfg`` (``{dotted key: value}``, sorted by
        key): what a run with ``cfg`` rolls its checkpoint out with."""
        out = {}
        for key in self.keys:
            node = cfg
            for part in key.split(".")[1:]:
                node = getattr(node, part)
            out[key] = copy.deepcopy(node)  # a mapping (the per-robot table) is not shared
        return dict(sorted(out.items()))

    def replace(self, cfg, values: Mapping[str, Any]):
        """A copy of the checkpoint's stage config ``cfg`` with the typed dotted ``values``; every
        changed section's ``__post_init__`` re-runs (its ValueError: a ConfigError naming the key
        and its valid values)."""
        return _replace(cfg, {k.split(".", 1)[1]: v for k, v in values.items()})


def _replace(cfg, changes: Mapping[str, Any]):
    """``cfg`` with ``{"field" or "section.field": value}`` (nested sections replaced too)."""
    here, inner = {}, {}
    for key, value in changes.items():
        head, _, rest = key.partition(".")
        if rest:
            inner.setdefault(head, {})[rest] = value
        else:
            here[head] = value
    for section, sub in inner.items():
        here[section] = _replace(getattr(cfg, section), sub)
    try:  # re-runs __post_init__ (names the key and its values)
        return dataclasses.replace(cfg, **here)
    except ValueError as err:
        raise ConfigError(str(err)) from None
