"""Test-time settings of a MOTIF policy: parsed, range-checked against H_a, and applied by
``load_actor`` (replan interval, flow steps / integrator, fixed noise) without retraining."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.config.overrides import ConfigError
from motif_rl.config.policy import PolicyStageConfig
from motif_rl.policy.actor import load_actor
from motif_rl.policy.modules import FlowSampler
from motif_rl.policy.rollout_settings import (
    ROLLOUT_KEYS,
    parse_rollout_settings,
    rollout_kwargs,
    with_rollout_settings,
)

from .conftest import H_A, tiny_conditioning
from .test_actor import obs, policy_ckpt  # noqa: F401 (fixture)

ALLOWED = "allowed keys: " + ", ".join(ROLLOUT_KEYS)


def test_words_are_typed_and_sorted():
    words = ["policy.flow.integrator=rk4", "policy.actor.n_action_steps=4"]
    assert parse_rollout_settings(words) == {
        "policy.actor.n_action_steps": 4,
        "policy.flow.integrator": "rk4",
    }
    assert list(parse_rollout_settings(words)) == sorted(parse_rollout_settings(words))
    assert parse_rollout_settings([]) == {}
    assert rollout_kwargs({"policy.flow.inference_steps": 8}) == {"inference_steps": 8}


@pytest.mark.parametrize(
    "word, message",
    [
        (
            "policy.model.hidden_size=8",
            "policy.model.hidden_size is not a test-time setting (it is fixed by training",
        ),
        ("policy.flow.num_buckets=10", "policy.flow.num_buckets is not a test-time setting"),
        ("policy.motif=none", "policy.motif is not a test-time setting"),
        ("foo.bar=1", "foo.bar is not a test-time setting (unknown key)"),
        ("policy.flow.inference_steps=many", "policy.flow.inference_steps expects an integer"),
        ("policy.actor.n_action_steps", "not of the form key=value"),
    ],
)
def test_bad_words_are_refused_naming_the_key_and_the_allowed_keys(word, message):
    with pytest.raises(ConfigError) as err:
        parse_rollout_settings([word])
    assert message in str(err.value) and "\n" not in str(err.value)
    if "test-time setting" in message:
        assert ALLOWED in str(err.value)


def test_the_same_key_twice_with_different_values_is_refused():
    with pytest.raises(ConfigError, match="given twice"):
        parse_rollout_settings(["policy.actor.n_action_steps=4", "policy.actor.n_action_steps=2"])


def test_values_are_range_checked_against_the_action_horizon():
    pcfg = PolicyStageConfig()
    out = with_rollout_settings(pcfg, 16, n_action_steps=16, inference_steps=8, integrator="rk4")
    assert (out.actor.n_action_steps, out.flow.inference_steps, out.flow.integrator) == (
        16,
        8,
        "rk4",
    )
    assert (pcfg.actor.n_action_steps, pcfg.flow.inference_steps) == (8, 4)  # not modified
    assert out.model == pcfg.model and out.flow.num_buckets == pcfg.flow.num_buckets
    for steps in (0, 17):
        with pytest.raises(ConfigError, match=rf"n_action_steps={steps} .* \[1, H_a=16\]"):
            with_rollout_settings(pcfg, 16, n_action_steps=steps)
    with pytest.raises(ConfigError, match=r"inference_steps must be >= 1, got 0"):
        with_rollout_settings(pcfg, 16, inference_steps=0)
    with pytest.raises(ConfigError, match=r"integrator must be one of \('euler', 'rk4'\)"):
        with_rollout_settings(pcfg, 16, integrator="rk5")
    with pytest.raises(ConfigError, match=r"noise_seed=-1 is out of range"):
        with_rollout_settings(pcfg, 16, noise_seed=-1)
    with pytest.raises(ConfigError, match="n_action_steps expects an integer"):
        with_rollout_settings(pcfg, 16, n_action_steps=2.5)


def _sampler(actor) -> FlowSampler:
    return next(m for m in actor.modules() if isinstance(m, FlowSampler))


def test_load_actor_applies_the_settings(policy_ckpt):  # noqa: F811
    from motif_rl.checkpoint import load_checkpoint

    trained = load_checkpoint(policy_ckpt).config["policy"]
    assert trained["actor"]["n_action_steps"] != 4  # so the setting below is a change
    default = load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning())
    assert default.wrapper.replan_interval == trained["actor"]["n_action_steps"]
    assert _sampler(default).flow.steps == trained["flow"]["inference_steps"] == 4
    actor = load_actor(
        policy_ckpt,
        "panda",
        conditioning=tiny_conditioning(),
        n_action_steps=4,
        inference_steps=2,
        integrator="rk4",
        noise_seed=3,
    )
    assert actor.wrapper.replan_interval == 4
    assert (_sampler(actor).flow.steps, _sampler(actor).flow.integrator) == (2, "rk4")
    # a new chunk every 4 steps: the executed entry's counter runs 1..4
    td = obs(B=1)
    counters, chunks = [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for step in range(9):
            td[keys.IS_INIT] = torch.tensor([[step == 0]])
            actor(td)
            counters.append(int(td["counter"].reshape(-1)[0]))
            chunks.append(td[keys.POLICY_ACTION_CHUNK].clone())
        reference = default(obs(B=1))[keys.POLICY_ACTION_CHUNK]
    assert counters == [1, 2, 3, 4, 1, 2, 3, 4, 1]
    assert chunks[0].shape == (1, H_A, 8)
    # another integrator, step count and fixed noise give another chunk for the same observation
    assert not torch.allclose(chunks[0], reference)


def test_load_actor_refuses_a_bad_setting_before_building(policy_ckpt):  # noqa: F811
    with pytest.raises(ConfigError, match=r"\[1, H_a=16\]"):
        load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning(), n_action_steps=17)
    with pytest.raises(ConfigError, match="n_action_steps=0"):
        load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning(), n_action_steps=0)


def test_a_per_robot_table_is_a_test_time_setting():
    word = "policy.actor.n_action_steps_by_robot={widowxai: 16, xarm6: 4}"
    settings = parse_rollout_settings([word])
    assert settings == {"policy.actor.n_action_steps_by_robot": {"widowxai": 16, "xarm6": 4}}
    assert rollout_kwargs(settings) == {"n_action_steps_by_robot": {"widowxai": 16, "xarm6": 4}}
    with pytest.raises(ConfigError, match="expects a mapping"):
        parse_rollout_settings(["policy.actor.n_action_steps_by_robot=16"])


def test_each_robot_gets_its_own_steps_and_a_lone_n_action_steps_clears_the_table():
    pcfg = with_rollout_settings(
        PolicyStageConfig(), 16, n_action_steps=12, n_action_steps_by_robot={"widowxai": 16}
    )
    assert [pcfg.actor.steps_for(r) for r in ("panda", "xarm6", "widowxai")] == [12, 12, 16]
    # changing only other settings keeps the table; a lone n_action_steps applies to every robot
    kept = with_rollout_settings(pcfg, 16, inference_steps=2)
    assert kept.actor.steps_for("widowxai") == 16
    uniform = with_rollout_settings(pcfg, 16, n_action_steps=8)
    assert [uniform.actor.steps_for(r) for r in ("panda", "widowxai")] == [8, 8]
    assert (
        with_rollout_settings(pcfg, 16, n_action_steps_by_robot={}).actor.steps_for("widowxai")
        == 12
    )


def test_a_per_robot_table_is_range_and_name_checked():
    pcfg = PolicyStageConfig()
    with pytest.raises(ConfigError, match=r"n_action_steps_by_robot.widowxai=17 .*\[1, H_a=16\]"):
        with_rollout_settings(pcfg, 16, n_action_steps_by_robot={"widowxai": 17})
    with pytest.raises(ConfigError, match=r"n_action_steps_by_robot.panda=0 .*\[1, H_a=16\]"):
        with_rollout_settings(pcfg, 16, n_action_steps_by_robot={"panda": 0})
    # a typo would be silently ignored: refused, naming the registered robots
    with pytest.raises(ConfigError, match="unknown robot 'widowx'; registered robots: panda"):
        with_rollout_settings(pcfg, 16, n_action_steps_by_robot={"widowx": 16})


def test_load_actor_executes_each_robots_own_steps(policy_ckpt):  # noqa: F811
    table = {"xarm6": 3}
    kw = {
        "conditioning": tiny_conditioning(),
        "n_action_steps": 5,
        "n_action_steps_by_robot": table,
    }
    assert load_actor(policy_ckpt, "xarm6", **kw).wrapper.replan_interval == 3
    assert load_actor(policy_ckpt, "panda", **kw).wrapper.replan_interval == 5
