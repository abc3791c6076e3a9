"""Test-time settings of the Diffusion Policy baseline: parsed, range-checked against the
checkpoint (K, the executed window H - To + 1 / H_a, the sampler's names) and applied by
``load_dp_actor`` (sampler and its denoising steps, replan interval, noise seed) without
retraining."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.baselines.actor import UNetSampler, load_dp_actor
from motif_rl.baselines.rollout_settings import (
    ROLLOUT_KEYS,
    executable_actions,
    parse_rollout_settings,
    rollout_kwargs,
    with_rollout_settings,
)
from motif_rl.checkpoint import load_checkpoint
from motif_rl.config import DiffusionPolicyConfig, load_recipe
from motif_rl.config.overrides import ConfigError
from motif_rl.train.diffusion_policy import train_diffusion_policy
from tests.baselines.test_unet_policy import tiny_config
from tests.policy.conftest import synthetic_sources  # noqa: F401 (fixture)
from tests.policy.test_actor import obs

ALLOWED = "allowed keys: " + ", ".join(ROLLOUT_KEYS)


def test_words_are_typed_and_sorted():
    words = ["baseline_dp.sampler=ddim", "baseline_dp.ddim_steps=16", "baseline_dp.noise_seed=3"]
    assert parse_rollout_settings(words) == {
        "baseline_dp.ddim_steps": 16,
        "baseline_dp.noise_seed": 3,
        "baseline_dp.sampler": "ddim",
    }
    assert list(parse_rollout_settings(words)) == sorted(parse_rollout_settings(words))
    assert rollout_kwargs({"baseline_dp.n_action_steps": "4"}) == {"n_action_steps": 4}


@pytest.mark.parametrize(
    "word, message",
    [
        ("baseline_dp.pred_horizon=8", "baseline_dp.pred_horizon is not a test-time setting of"),
        ("baseline_dp.unet.kernel_size=3", "(it is fixed by training (retrain the baseline"),
        ("baseline_dp.num_train_steps=50", "baseline_dp.num_train_steps is not a test-time"),
        ("baseline_dp.steps=4", "baseline_dp.steps is not a test-time setting of the Diffusion "),
        ("baseline_dp.ddim_steps=many", "baseline_dp.ddim_steps expects an integer"),
    ],
)
def test_bad_words_are_refused_naming_the_key_and_the_allowed_keys(word, message):
    with pytest.raises(ConfigError) as err:
        parse_rollout_settings([word])
    assert message in str(err.value) and "\n" not in str(err.value)
    if "test-time setting" in str(err.value):
        assert ALLOWED in str(err.value)


def test_values_are_range_checked_against_the_checkpoint():
    unet = DiffusionPolicyConfig(sampler="ddim", ddim_steps=16)  # H = 16, To = 2, K = 100
    assert executable_actions(unet, 16) == 15  # chunk[To - 1:] = a_t .. a_{t+14}
    out = with_rollout_settings(unet, 16, sampler="ddpm", n_action_steps=15, noise_seed=7)
    assert (out.sampler, out.n_action_steps, out.noise_seed) == ("ddpm", 15, 7)
    assert (unet.sampler, unet.n_action_steps) == ("ddim", 8)  # not modified
    assert with_rollout_settings(unet, 16, ddim_steps=100).ddim_steps == 100  # ddim: the ckpt's
    for steps in (0, 16):
        with pytest.raises(ConfigError, match=rf"n_action_steps={steps} .* \[1, 15\] \(pred_hor"):
            with_rollout_settings(unet, 16, n_action_steps=steps)
    three = DiffusionPolicyConfig(obs_horizon=3, n_action_steps=4)
    with pytest.raises(ConfigError, match=r"\[1, 14\]"):  # 16 - 3 + 1
        with_rollout_settings(three, 16, n_action_steps=15)
    transformer = DiffusionPolicyConfig(arch="transformer", pred_horizon=4)
    assert with_rollout_settings(transformer, 12, n_action_steps=12).n_action_steps == 12
    with pytest.raises(ConfigError, match=r"\[1, 12\] \(the checkpoint's action horizon H_a\)"):
        with_rollout_settings(transformer, 12, n_action_steps=13)
    for steps in (0, 101):
        with pytest.raises(ConfigError, match=rf"ddim_steps={steps} .* \[1, num_train_steps=100\]"):
            with_rollout_settings(unet, 16, ddim_steps=steps)
    with pytest.raises(
        ConfigError, match=r"baseline_dp.sampler must be 'ddpm' or 'ddim', got 'dpm'"
    ):
        with_rollout_settings(unet, 16, sampler="dpm")
    with pytest.raises(ConfigError, match=r"noise_seed=-1 is out of range: it must be >= 0"):
        with_rollout_settings(unet, 16, noise_seed=-1)
    # DDIM's step count means nothing to DDPM (all K steps): refused, not silently ignored
    with pytest.raises(
        ConfigError, match=r"ddim_steps=8 has no effect with .*sampler=ddpm \(given"
    ):
        with_rollout_settings(unet, 16, sampler="ddpm", ddim_steps=8)
    ddpm = DiffusionPolicyConfig()  # sampler ddpm
    with pytest.raises(ConfigError, match=r"sampler=ddpm \(the checkpoint's; .*sampler=ddim"):
        with_rollout_settings(ddpm, 16, ddim_steps=8)
    assert with_rollout_settings(ddpm, 16, sampler="ddim", ddim_steps=8).ddim_steps == 8


@pytest.fixture(scope="module")
def ddim_ckpt(tmp_path_factory, synthetic_sources):  # noqa: F811
    """A tiny U-Net DP trained (3 steps) to roll out with DDIM 4, 8 executed actions."""
    return train_diffusion_policy(
        load_recipe("cpu"),
        tiny_config(sampler="ddim", ddim_steps=4, n_action_steps=8),
        tmp_path_factory.mktemp("dp-ddim"),
        sources=synthetic_sources,
        progress=False,
    )


def _denoiser_calls(actor) -> list[int]:
    """Counts the U-Net's calls (one per denoising step) into the returned list."""
    calls = [0]
    sampler = next(m for m in actor.modules() if isinstance(m, UNetSampler))

    def hook(*_):
        calls[0] += 1

    sampler.policy.unet.register_forward_hook(hook)
    return calls


def test_load_dp_actor_applies_the_settings(ddim_ckpt):
    trained = load_checkpoint(ddim_ckpt).config["baseline_dp"]
    assert (trained["sampler"], trained["ddim_steps"], trained["n_action_steps"]) == ("ddim", 4, 8)
    default = load_dp_actor(ddim_ckpt, "panda")
    tuned = load_dp_actor(ddim_ckpt, "panda", sampler="ddpm", n_action_steps=3, noise_seed=5)
    fewer = load_dp_actor(ddim_ckpt, "panda", ddim_steps=2)
    assert default.wrapper.replan_interval == 8 and tuned.wrapper.replan_interval == 3
    samplers = [
        next(m for m in a.modules() if isinstance(m, UNetSampler)) for a in (default, tuned)
    ]
    assert [(s.sampler, s.ddim_steps, s.noise_seed) for s in samplers] == [
        ("ddim", 4, 0),
        ("ddpm", 4, 5),
    ]
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        # DDPM runs all K = 100 denoising steps per chunk, DDIM its ddim_steps
        counts = []
        for actor in (default, tuned, fewer):
            calls = _denoiser_calls(actor)
            actor(obs("panda", B=1))
            counts.append(calls[0])
        assert counts == [4, 100, 2]
        a = default(obs("panda", B=1))[keys.POLICY_ACTION_CHUNK]
        b = tuned(obs("panda", B=1))[keys.POLICY_ACTION_CHUNK]
        assert a.shape == b.shape == (1, 15, 8) and not torch.allclose(a, b)
        # a new chunk every 3 env steps (the observation changes every step)
        td, chunks = obs("panda", B=1), []
        for step in range(7):
            td.set(keys.PROPRIO, torch.full_like(td[keys.PROPRIO], 0.1 * step))
            td.set(keys.IS_INIT, torch.tensor([[step == 0]]))
            td = tuned(td)
            chunks.append(td[keys.POLICY_ACTION_CHUNK].clone())
    same = [torch.equal(chunks[i], chunks[i - 1]) for i in range(1, 7)]
    assert same == [True, True, False, True, True, False]


def test_a_deterministic_sample_without_chunk_seeds_is_refused(ddim_ckpt):
    actor = load_dp_actor(ddim_ckpt, "panda")
    sampler = next(m for m in actor.modules() if isinstance(m, UNetSampler))
    p = sampler.policy
    cond = torch.zeros(2, p.obs_horizon * p.shapes.obs_dim + p.num_robots)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        with pytest.raises(ValueError, match="needs each row's chunk seed"):
            sampler(cond)  # one shared draw for every chunk was the DDIM collapse
        seeded = sampler(cond, torch.tensor([1, 2]))
    assert seeded.shape[0] == 2 and not torch.equal(seeded[0], seeded[1])


def test_load_dp_actor_refuses_a_bad_setting_before_building(ddim_ckpt):
    with pytest.raises(ConfigError, match=r"n_action_steps=16 .* \[1, 15\]"):
        load_dp_actor(ddim_ckpt, "panda", n_action_steps=16)
    with pytest.raises(ConfigError, match="ddim_steps=8 has no effect"):
        load_dp_actor(ddim_ckpt, "panda", sampler="ddpm", ddim_steps=8)
