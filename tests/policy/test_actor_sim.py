"""The actor inside a TorchRL collector on real ManiSkill envs (needs the simulator)."""

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs import Compose, InitTracker, SerialEnv, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.policy.actor import load_actor, with_init_tracker

from .conftest import tiny_conditioning
from .test_actor import policy_ckpt  # noqa: F401 (fixture)

pytestmark = pytest.mark.sim


def _env(max_steps: int):
    def make():
        from motif_rl.envs import make_env

        return TransformedEnv(
            make_env("panda", "PushCube", seed=0),
            Compose(StepCounter(max_steps=max_steps), InitTracker()),
        )

    return make


def test_collector_two_envs_of_different_episode_lengths(policy_ckpt):  # noqa: F811
    env = SerialEnv(2, [_env(5), _env(7)])
    actor = load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning(), n_action_steps=4)
    collector = Collector(
        env,
        actor,
        frames_per_batch=2 * 12,
        total_frames=2 * 12,
        exploration_type=ExplorationType.RANDOM,
    )
    try:
        data = next(iter(collector))
    finally:
        collector.shutdown()  # closes the env too
    data = data.reshape(2, -1)  # (env, time)
    assert data.shape[1] == 12
    counter = data["counter"].reshape(2, 12)
    is_init = data[keys.IS_INIT].reshape(2, 12)
    # env 0 resets every 5 steps, env 1 every 7; a chunk lasts 4 steps unless a reset comes first
    assert is_init[0].nonzero().reshape(-1).tolist() == [0, 5, 10]
    assert is_init[1].nonzero().reshape(-1).tolist() == [0, 7]
    assert counter[0].tolist() == [1, 2, 3, 4, 1, 1, 2, 3, 4, 1, 1, 2]
    assert counter[1].tolist() == [1, 2, 3, 4, 1, 2, 3, 1, 2, 3, 4, 1]
    chunk, action = (
        data[keys.POLICY_ACTION_CHUNK].reshape(2, 12, 16, 8),
        data[keys.ACTION].reshape(2, 12, 8),
    )
    idx = (counter - 1).long()
    torch.testing.assert_close(action, chunk[torch.arange(2)[:, None], torch.arange(12)[None], idx])


def test_single_env_deterministic_rollouts_repeat(policy_ckpt):  # noqa: F811
    from motif_rl.envs import make_env

    env = with_init_tracker(make_env("panda", "PushCube", seed=0))
    actor = load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning(), env=env)
    runs = []
    for _ in range(2):
        env.set_seed(3)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            runs.append(env.rollout(10, actor, break_when_any_done=False))
    torch.testing.assert_close(runs[0][keys.ACTION], runs[1][keys.ACTION])
    torch.testing.assert_close(runs[0]["next", keys.PROPRIO], runs[1]["next", keys.PROPRIO])
    assert runs[0][keys.ACTION].shape == (1, 10, 8)
    env.close()
