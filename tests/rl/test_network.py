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


@pytest.mark.parametrize("log_std", [-3.0, 0.0])
def test_sac_exploration_noise_starts_at_log_std_init(log_std):
    cfg = ResidualConfig(sac=SACSection(net_arch=[16, 16], buffer_size=10, log_std_init=log_std))
    model = make_model(cfg, _BoxEnv())
    obs = np.random.default_rng(0).normal(size=(2000, 5)).astype(np.float32)
    sampled, _ = model.predict(obs, deterministic=False)
    # zero-mean Gaussian of std e^log_std, squashed by tanh: its spread, per dim
    z = np.random.default_rng(1).normal(size=(200_000,)) * np.exp(log_std)
    expected = np.tanh(z).std()
    np.testing.assert_allclose(sampled.std(axis=0), expected, rtol=0.1)
    assert (sampled.std() < 0.1) == (log_std == -3.0)  # -3: the base is barely perturbed


def test_residual_penalty_charges_the_mean_square_of_the_residual():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from motif_rl.rl.penalty import ResidualPenalty

    class _Rewarding(_BoxEnv):
        def step(self, action):
            return self.observation_space.sample(), 1.0, False, False, {}

    venv = ResidualPenalty(DummyVecEnv([_Rewarding, _Rewarding]), coef=0.5)
    venv.reset()
    _, rewards, _, _ = venv.step(np.array([[0.0, 0.0, 0.0], [1.0, -1.0, 0.5]], dtype=np.float32))
    np.testing.assert_allclose(rewards, [1.0, 1.0 - 0.5 * (1 + 1 + 0.25) / 3], rtol=1e-6)
    assert venv.get_attr("observation_space")[0].shape == (5,)  # attributes pass through
    with pytest.raises(ValueError, match="residual_penalty must be >= 0"):
        ResidualPenalty(DummyVecEnv([_Rewarding]), coef=-1.0)


class _Noisy(_BoxEnv):
    """Random observations, reward = the first action dim."""

    def step(self, action):
        return self.observation_space.sample(), float(action[0]), False, False, {}


def test_actor_warmup_trains_only_the_critics_first():
    sac = SACSection(
        net_arch=[16, 16], buffer_size=200, learning_starts=10, batch_size=8, actor_warmup_steps=40
    )
    model = make_model(ResidualConfig(sac=sac, progress_bar=False), _Noisy())

    def snapshot():
        return (
            [p.detach().clone() for p in model.actor.parameters()],
            [p.detach().clone() for p in model.critic.parameters()],
            model.log_ent_coef.detach().clone(),
        )

    actor0, critic0, ent0 = snapshot()
    model.learn(total_timesteps=45)  # updates at steps 10..45, all inside the warm-up
    actor1, critic1, ent1 = snapshot()
    assert all(torch.equal(a, b) for a, b in zip(actor0, actor1))
    assert torch.equal(ent0, ent1)
    assert not all(torch.equal(a, b) for a, b in zip(critic0, critic1))
    model.learn(total_timesteps=20, reset_num_timesteps=False)  # past 10 + 40
    actor2, _, _ = snapshot()
    assert not all(torch.equal(a, b) for a, b in zip(actor1, actor2))


def test_actor_lr_scale_slows_only_the_actor():
    sac = SACSection(
        net_arch=[16, 16], buffer_size=200, learning_starts=10, batch_size=8, actor_lr_scale=0.01
    )
    model = make_model(ResidualConfig(sac=sac, progress_bar=False), _Noisy())
    model.learn(total_timesteps=30)
    lr = sac.learning_rate
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(0.01 * lr)
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(lr)
    assert model.ent_coef_optimizer.param_groups[0]["lr"] == pytest.approx(lr)
    with pytest.raises(ValueError, match="actor_lr_scale must be in \\(0, 1\\]"):
        SACSection(actor_lr_scale=0.0)
