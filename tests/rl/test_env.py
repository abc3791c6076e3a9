"""ResidualEnv (the CPU path, one env) on a one-row fake env: no simulator needed.

SB3's env checker, zero residual == the base actor, the episode seeds, no self-reset, and the
same MDP step as BatchedResidualVecEnv (both run ``motif_rl.rl.mdp.ResidualMDP``).
"""

import numpy as np
import pytest
import torch
from torchrl.envs import InitTracker, TransformedEnv

from motif_rl import keys
from motif_rl.eval.policies import hold_policy
from motif_rl.rl.env import ResidualEnv
from motif_rl.rl.vec_env import BatchedResidualVecEnv
from motif_rl.seeds import EVAL_SEED_OFFSET
from tests.rl.fake_batched_env import FakeBatchedPairEnv

ROBOT, TASK = "widowxai", "PushCube"
A = 7


@pytest.fixture
def fake_envs(monkeypatch):
    """``make_env`` replaced by one-row fakes of 4-step episodes; returns the fakes built."""
    built = []

    def make_env(robot, task, reward_mode="normalized_dense", ignore_terminations=True):
        built.append(FakeBatchedPairEnv([4], ignore_terminations=ignore_terminations))
        return built[-1]

    monkeypatch.setattr("motif_rl.envs.make_env", make_env)
    return built


def test_sb3_check_env(fake_envs):
    from stable_baselines3.common.env_checker import check_env

    env = ResidualEnv(ROBOT, TASK, "hold", alpha=0.2)
    check_env(env, warn=False)
    assert env.action_space.shape == (A,) and env.observation_space.shape == (env.layout.dim,)


def test_zero_residual_is_the_base_actor_and_the_episode_is_not_reset(fake_envs):
    env = ResidualEnv(ROBOT, TASK, "hold")
    obs, info = env.reset(options={"episode_seed": 5})
    assert info == {"episode_seed": 5} and fake_envs[0].resets[-1] == ([0], 5)
    assert obs.shape == (env.layout.dim,) and obs.dtype == np.float32
    for t in range(4):
        proposed = env.base_action.copy()
        obs, reward, terminated, truncated, info = env.step(np.zeros(A, np.float32))
        assert np.array_equal(env.last_action, proposed) and isinstance(reward, float)
        assert not terminated and truncated == (t == 3)
    assert info["is_success"] is False and len(fake_envs[0].resets) == 1  # SB3 resets it
    ref = TransformedEnv(FakeBatchedPairEnv([4]), InitTracker())
    with torch.no_grad():
        td = ref.rollout(4, hold_policy(ROBOT))
    np.testing.assert_array_equal(
        torch.stack(fake_envs[0].executed, 1).numpy(), td[keys.ACTION].numpy()
    )


def test_episode_seeds_come_from_the_reset_seed_below_the_evaluation_seeds(fake_envs):
    env = ResidualEnv(ROBOT, TASK, "hold")
    seeds = [env.reset(seed=3)[1]["episode_seed"], env.reset()[1]["episode_seed"]]
    again = ResidualEnv(ROBOT, TASK, "hold")
    assert [again.reset(seed=3)[1]["episode_seed"], again.reset()[1]["episode_seed"]] == seeds
    assert all(0 <= s < EVAL_SEED_OFFSET for s in seeds) and seeds[0] != seeds[1]
    assert [seed for _, seed in fake_envs[0].resets] == seeds


def test_the_cpu_env_and_the_batched_env_take_the_same_step(fake_envs):
    env = ResidualEnv(ROBOT, TASK, "hold", alpha=0.3)
    vec = BatchedResidualVecEnv(ROBOT, TASK, "hold", env=FakeBatchedPairEnv([4]), alpha=0.3)
    vec.seed(0)
    obs_vec = vec.reset()
    obs, _ = env.reset(seed=0)  # the fakes start alike whatever the seed
    rng = np.random.default_rng(0)
    for _ in range(3):
        np.testing.assert_array_equal(obs, obs_vec[0])
        r = rng.uniform(-1, 1, A).astype(np.float32)
        obs, reward, *_ = env.step(r)
        obs_vec, reward_vec, *_ = vec.step(r[None])
        assert reward == float(reward_vec[0])
        np.testing.assert_array_equal(env.last_action, vec.last_action[0])
