"""``SuccessBonus`` (motif_rl.rl.bonus) and its place among the training-reward terms."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from motif_rl.config.residual import ResidualConfig
from motif_rl.rl.bonus import SuccessBonus
from motif_rl.rl.penalty import ResidualPenalty
from motif_rl.rl.train import with_reward_terms


class _Succeeding(gym.Env):
    """Reward 0.5 every step; ``info["success"]`` on odd steps."""

    observation_space = gym.spaces.Box(-1, 1, (2,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (3,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.zeros(2, np.float32), 0.5, False, False, {"success": self.t % 2 == 1}


class _Silent(_Succeeding):
    def step(self, action):
        obs, reward, term, trunc, _ = super().step(action)
        return obs, reward, term, trunc, {}


def _step(venv, n=1):
    venv.reset()
    out = []
    for _ in range(n):
        _, rewards, _, _ = venv.step(np.zeros((venv.num_envs, 3), np.float32))
        out.append(rewards.copy())
    return np.stack(out)


def test_the_bonus_is_paid_on_success_steps_only():
    rewards = _step(SuccessBonus(DummyVecEnv([_Succeeding]), bonus=2.0), n=4)[:, 0]
    np.testing.assert_allclose(rewards, [2.5, 0.5, 2.5, 0.5])


def test_an_env_without_a_success_flag_is_refused_by_name():
    venv = SuccessBonus(DummyVecEnv([_Succeeding, _Silent]), bonus=1.0)
    with pytest.raises(KeyError, match=r"envs \[1\] have none"):
        _step(venv)


@pytest.mark.parametrize("bonus", [-1.0, float("nan")])
def test_a_negative_or_nan_bonus_is_refused(bonus):
    with pytest.raises(ValueError, match="success_bonus must be a finite number >= 0"):
        SuccessBonus(DummyVecEnv([_Succeeding]), bonus=bonus)
    with pytest.raises(ValueError, match="success_bonus must be a finite number >= 0"):
        ResidualConfig(success_bonus=bonus)


def test_reward_terms_wrap_only_what_is_switched_on():
    plain = DummyVecEnv([_Succeeding])
    assert with_reward_terms(plain, ResidualConfig(residual_penalty=0.0)) is plain
    both = with_reward_terms(
        DummyVecEnv([_Succeeding]), ResidualConfig(residual_penalty=0.2, success_bonus=1.0)
    )
    assert isinstance(both, ResidualPenalty) and isinstance(both.venv, SuccessBonus)
    # zero residual: no penalty, so the bonus alone shows
    np.testing.assert_allclose(_step(both, n=2)[:, 0], [1.5, 0.5])
