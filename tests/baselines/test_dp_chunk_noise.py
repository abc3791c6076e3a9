"""The noise of the U-Net DP's chunks in DETERMINISTIC rollouts: fresh for every plan, a fixed
function of (noise_seed, episode seed, env step), independent of the other envs of a batch."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.baselines.actor import EPISODE_STEP, load_dp_actor
from tests.baselines.test_unet_policy import unet_ckpt  # noqa: F401 (fixture)
from tests.policy.conftest import synthetic_sources  # noqa: F401 (fixture)
from tests.policy.test_actor import obs
from tests.policy.test_chunk_noise import assert_fresh_per_plan_and_repeatable


@pytest.mark.parametrize("sampler", ["ddim", "ddpm"])
def test_every_plan_draws_its_own_noise_and_an_episode_repeats_exactly(unet_ckpt, sampler):  # noqa: F811
    actor = load_dp_actor(unet_ckpt, "panda", sampler=sampler, n_action_steps=2)
    assert_fresh_per_plan_and_repeatable(actor, obs("panda", B=2), 1e-3)


def test_the_history_counts_the_env_steps_of_each_episode(unet_ckpt):  # noqa: F811
    actor = load_dp_actor(unet_ckpt, "panda", sampler="ddim")
    td, seen = obs("panda", B=2), []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for step in range(4):
            td.set(keys.IS_INIT, torch.tensor([[step == 0], [step in (0, 3)]]))
            td = actor(td)
            seen.append(td[EPISODE_STEP].tolist())
    assert seen == [[0, 0], [1, 1], [2, 2], [3, 0]]  # env 1 was reset at step 3
