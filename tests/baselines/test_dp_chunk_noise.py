"""The noise of the U-Net DP's chunks in DETERMINISTIC rollouts: fresh for every plan, a fixed
function of (noise_seed, episode seed, env step), independent of the other envs of a batch."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.baselines.actor import EPISODE_STEP, load_dp_actor
from tests.baselines.test_unet_policy import unet_ckpt  # noqa: F401 (fixture)
from tests.policy.conftest import synthetic_sources  # noqa: F401 (fixture)
from tests.policy.test_actor import obs


def _plans(actor, td: TensorDict, episode_seeds: list[int], steps: int) -> list[torch.Tensor]:
    """The chunk each env step executes from, over ``steps`` env steps of one episode on a
    constant observation (the history and all but the step repeat)."""
    td = td.clone()
    td.set(keys.EPISODE_SEED, torch.tensor(episode_seeds))
    out = []
    for step in range(steps):
        td.set(keys.IS_INIT, torch.full((td.shape[0], 1), step == 0))
        td = actor(td)
        out.append(td[keys.POLICY_ACTION_CHUNK].clone())
    return out


@pytest.mark.parametrize("sampler", ["ddim", "ddpm"])
def test_every_plan_draws_its_own_noise_and_an_episode_repeats_exactly(unet_ckpt, sampler):  # noqa: F811
    actor = load_dp_actor(unet_ckpt, "panda", sampler=sampler, n_action_steps=2)
    td = obs("panda", B=2)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        first = _plans(actor, td, [10**6, 10**6 + 1], 6)
        again = _plans(actor, td, [10**6, 10**6 + 1], 6)  # the same episodes from is_init
        alone = _plans(actor, td[1:], [10**6 + 1], 6)  # env 1 without env 0 beside it
        swapped = _plans(actor, td, [10**6 + 1, 10**6], 6)
    plans = [first[s] for s in (0, 2, 4)]  # replanning every 2 steps on the same observation
    for a, b in ((0, 1), (1, 2), (0, 2)):
        assert (plans[a] - plans[b]).abs().amax() > 1e-3, (sampler, a, b)  # fresh noise
    assert torch.equal(first[1], first[0])  # a chunk is executed until the next plan
    for s in range(6):
        torch.testing.assert_close(again[s], first[s], rtol=0, atol=0)
        torch.testing.assert_close(alone[s][0], first[s][1])  # the batch does not matter
        assert not torch.allclose(swapped[s], first[s])  # the episode seed does


def test_the_history_counts_the_env_steps_of_each_episode(unet_ckpt):  # noqa: F811
    actor = load_dp_actor(unet_ckpt, "panda", sampler="ddim")
    td, seen = obs("panda", B=2), []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for step in range(4):
            td.set(keys.IS_INIT, torch.tensor([[step == 0], [step in (0, 3)]]))
            td = actor(td)
            seen.append(td[EPISODE_STEP].tolist())
    assert seen == [[0, 0], [1, 1], [2, 2], [3, 0]]  # env 1 was reset at step 3
