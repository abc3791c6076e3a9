"""ResidualEnv against the real simulator: API checks, zero residual = base actor, alpha bounds,
chunk phase."""

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.modules.tensordict_module.actors import MultiStepActorWrapper

from motif_rl import keys
from motif_rl.embodiment import get_embodiment
from motif_rl.eval.policies import hold_policy

pytestmark = pytest.mark.sim

ROBOT, TASK = "widowxai", "PushCube"


@pytest.fixture(scope="module")
def env():
    from motif_rl.rl.env import ResidualEnv

    e = ResidualEnv(ROBOT, TASK, "hold", alpha=[0.05, 0.1, 0.2, 0.1, 0.1, 0.1, 0.5])
    yield e
    e.close()


def test_gymnasium_and_sb3_check_env(env):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=False)
    spec = get_embodiment(ROBOT)
    assert env.action_space.shape == (spec.action_dim,)
    assert env.observation_space.shape == (spec.proprio_dim + 7 + 7 * 2 + spec.action_dim,)


def test_zero_residual_reproduces_the_base_actor_exactly(env):
    steps, seed = 25, 123
    env.reset(options={"episode_seed": seed})
    executed = []
    for _ in range(steps):
        proposed = env.base_action.copy()
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        assert np.array_equal(env.last_action, proposed)
        executed.append(env.last_action.copy())
    # the same episode, stepped by torchrl with the base actor alone
    from motif_rl.envs import make_env

    ref = TransformedEnv(make_env(ROBOT, TASK), InitTracker())
    ref.set_seed(seed)
    with torch.no_grad():
        td = ref.rollout(steps, hold_policy(ROBOT), break_when_any_done=False)
    ref.close()
    np.testing.assert_array_equal(np.stack(executed), td[keys.ACTION][0].numpy())


def test_alpha_bounds_each_dimension(env):
    env.reset(seed=1)
    rs = env.residual_action
    limit = (rs.alpha * (rs.high - rs.low) / 2).numpy()
    reached = np.zeros_like(limit, dtype=bool)
    for i in range(30):
        base = env.base_action.copy()
        residual = np.sign(np.random.default_rng(i).normal(size=limit.shape)).astype(
            np.float32
        )  # the extremes +-1
        obs, reward, terminated, truncated, info = env.step(residual)
        delta = np.abs(env.last_action - base)
        assert (delta <= limit + 1e-5).all()
        reached |= np.isclose(delta, limit, rtol=1e-4)
        assert (
            isinstance(reward, float) and not terminated
        )  # ignore_terminations: success never terminates
    assert reached[:-1].any()  # not everything was clipped away by the joint limits


class _HoldChunk(torch.nn.Module):
    """proprio (B, 2J) -> a chunk (B, H, A) repeating the hold action."""

    def __init__(self, robot, horizon):
        super().__init__()
        self.hold, self.horizon = hold_policy(robot).module, horizon

    def forward(self, proprio):
        return (
            self.hold(proprio).unsqueeze(-2).expand(*proprio.shape[:-1], self.horizon, -1).clone()
        )


def test_chunking_base_actor_gives_the_phase_and_restarts_it_with_the_episode():
    from motif_rl.rl.env import ResidualEnv

    inner = TensorDictModule(
        _HoldChunk(ROBOT, 4), in_keys=[keys.PROPRIO], out_keys=[keys.POLICY_ACTION_CHUNK]
    )
    actor = MultiStepActorWrapper(
        inner,
        n_steps=4,
        action_keys=[keys.ACTION],
        chunk_keys=[keys.POLICY_ACTION_CHUNK],
        replan_interval=2,
    )
    env = ResidualEnv(ROBOT, TASK, actor=actor)
    try:
        assert env.layout.phase
        obs, _ = env.reset(seed=0)
        phases = [obs[-1]]
        for _ in range(4):
            obs, *_ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
            phases.append(obs[-1])
        assert phases == [0.0, 0.5, 0.0, 0.5, 0.0]
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))  # mid-chunk (phase 0.5) ...
        obs, _ = env.reset(seed=1)
        assert obs[-1] == 0.0  # ... and the new episode plans a fresh chunk
    finally:
        env.close()
