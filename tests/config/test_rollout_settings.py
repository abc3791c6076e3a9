"""``RolloutSettings``: one family's test-time keys typed by nested config sections, applied as a
re-validated copy, and a table that names no config key refused when it is built."""

import pytest

from motif_rl.config.diffusion_policy import DiffusionPolicyConfig
from motif_rl.config.overrides import ConfigError
from motif_rl.config.policy import PolicyStageConfig
from motif_rl.config.rollout_settings import RolloutSettings

KEYS = {"policy.flow.integrator": "integrator", "policy.actor.n_action_steps": "n_action_steps"}


def _settings(keys=KEYS, config=PolicyStageConfig, section="policy"):
    return RolloutSettings(config, section, keys, of="a test stage", retrain="it")


def test_keys_are_typed_through_their_sections_and_round_trip_to_loader_keywords():
    s = _settings()
    parsed = s.parse(["policy.flow.integrator=rk4", "policy.actor.n_action_steps=3"])
    assert parsed == {"policy.actor.n_action_steps": 3, "policy.flow.integrator": "rk4"}
    assert s.kwargs(parsed) == {"n_action_steps": 3, "integrator": "rk4"}
    assert s.given(n_action_steps="3", integrator=None) == {"policy.actor.n_action_steps": 3}


def test_replace_changes_only_the_given_fields_and_re_validates_their_section():
    pcfg = PolicyStageConfig()
    out = _settings().replace(pcfg, {"policy.flow.integrator": "rk4"})
    assert out.flow.integrator == "rk4" and pcfg.flow.integrator != "rk4"
    assert out.actor == pcfg.actor and out.model == pcfg.model
    with pytest.raises(ConfigError, match=r"policy.flow.integrator must be one of"):
        _settings().replace(pcfg, {"policy.flow.integrator": "heun"})


def test_values_read_a_configs_own_settings_back_as_replace_would_set_them():
    keys = {**KEYS, "policy.actor.n_action_steps_by_robot": "n_action_steps_by_robot"}
    s = _settings(keys)
    pcfg = s.replace(
        PolicyStageConfig(),
        {"policy.flow.integrator": "rk4", "policy.actor.n_action_steps_by_robot": {"xarm6": 3}},
    )
    values = s.values(pcfg)
    assert values == {
        "policy.actor.n_action_steps": pcfg.actor.n_action_steps,
        "policy.actor.n_action_steps_by_robot": {"xarm6": 3},
        "policy.flow.integrator": "rk4",
    }
    assert list(values) == sorted(values) and s.replace(PolicyStageConfig(), values) == pcfg
    values["policy.actor.n_action_steps_by_robot"]["xarm6"] = 9  # a copy, not the config's
    assert pcfg.actor.n_action_steps_by_robot == {"xarm6": 3}


def test_the_wording_names_the_family_and_what_to_retrain():
    with pytest.raises(
        ConfigError,
        match=r"^policy.flow.num_buckets is not a test-time setting of a test stage \(it is fixed "
        r"by training \(retrain it to change it\)\); allowed keys: policy.flow.integrator, "
        r"policy.actor.n_action_steps$",
    ):
        _settings().check({"policy.flow.num_buckets": 4})
    with pytest.raises(ConfigError, match=r"policy.nope is not a test-time .*\(unknown key\)"):
        _settings().parse(["policy.nope=1"])


@pytest.mark.parametrize(
    "keys, message",
    [
        ({"policy.flow.nope": "nope"}, r"\['policy.flow.nope'\] are not keys of PolicyStageConfig"),
        ({"baseline_dp.sampler": "sampler"}, r"are not keys of PolicyStageConfig"),
        (
            {"policy.flow.integrator": "x", "policy.flow.inference_steps": "x"},
            r"share a loader keyword",
        ),
    ],
)
def test_a_table_that_names_no_config_key_is_refused(keys, message):
    with pytest.raises(ValueError, match=message):
        _settings(keys)


def test_a_flat_config_works_as_well():
    s = _settings({"baseline_dp.sampler": "sampler"}, DiffusionPolicyConfig, "baseline_dp")
    assert s.replace(DiffusionPolicyConfig(), s.given(sampler="ddim")).sampler == "ddim"
