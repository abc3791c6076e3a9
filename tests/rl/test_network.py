"""The exported residual (plain nn.Module) computes exactly SB3's deterministic action."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from motif_rl.config.residual import PPOSection, ResidualConfig, SACSection
from motif_rl.rl.algorithms import make_model
from motif_rl.rl.export import residual_from_sb3


class _BoxEnv(gym.Env):
    observation_space = gym.spaces.Box(-np.inf, np.inf, (5,), dtype=np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


def _model(algo, zero_init):
    cfg = ResidualConfig(
        algo=algo,
        zero_init=zero_init,
        sac=SACSection(net_arch=[16, 16], buffer_size=10),
        ppo=PPOSection(net_arch=[16, 16], n_steps=8, batch_size=8),
    )
    return make_model(cfg, _BoxEnv())


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_zero_init_starts_at_zero_residual(algo):
    model = _model(algo, zero_init=True)
    obs = np.random.default_rng(0).normal(size=(32, 5)).astype(np.float32) * 3
    action, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(action, np.zeros_like(action))
    assert torch.equal(residual_from_sb3(model)(torch.as_tensor(obs)), torch.zeros(32, 3))


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_export_matches_sb3_predict(algo):
    model = _model(algo, zero_init=False)
    torch.manual_seed(0)
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(torch.randn_like(p))  # make the outputs large enough to exercise tanh / clipping
    obs = np.random.default_rng(1).normal(size=(64, 5)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    got = residual_from_sb3(model)(torch.as_tensor(obs)).detach().numpy()
    assert np.abs(expected).max() > 0.5
    np.testing.assert_allclose(got, expected, atol=1e-6)
