"""run_expert(..., hold_steps=K): K more steps after the first success, the last action held."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from motif_rl.envs import make_maniskill_env
from motif_rl.experts import run_expert

pytestmark = pytest.mark.sim

SEED = 1


class _Actions(gym.Wrapper):
    """Records every action sent and the success flag of every step."""

    def reset(self, **kwargs):
        self.actions, self.success = [], []
        return self.env.reset(**kwargs)

    def step(self, action):
        out = self.env.step(action)
        self.actions.append(np.array(action, copy=True))
        self.success.append(bool(out[4]["success"]))
        return out


class _LosesSuccess(_Actions):
    """Reports the task unsolved from the 3rd step after its first success on."""

    def step(self, action):
        obs, rew, term, trunc, info = super().step(action)
        if sum(self.success) > 2:
            info = dict(info, success=torch.zeros_like(info["success"]))
        return obs, rew, term, trunc, info


@pytest.fixture(scope="module")
def env():
    env = _Actions(make_maniskill_env("panda", "PushCube", obs="state"))
    yield env
    env.close()


def test_hold_adds_exactly_k_steps_repeating_the_last_action(env):
    plain = run_expert(env, SEED)
    before = list(env.actions)
    held = run_expert(env, SEED, hold_steps=5)
    assert plain.success and held.success, (plain.reason, held.reason)
    assert (plain.held, held.held) == (0, 5)
    assert held.steps == plain.steps + 5 == len(env.actions)
    n = plain.steps
    np.testing.assert_array_equal(np.stack(env.actions[:n]), np.stack(before))  # same episode
    for a in env.actions[n:]:  # arm targets and gripper command of the success step, unchanged
        np.testing.assert_array_equal(a, env.actions[n - 1])
    assert env.success[n - 1] and not any(env.success[: n - 1])  # first success at step n
    assert all(env.success[n:])  # a pushed cube stays on its goal while the arm holds still


def test_hold_stops_at_truncation_and_keeps_the_episode(env):
    limit = env.unwrapped.pair_spec.max_episode_steps
    result = run_expert(env, SEED, hold_steps=10 * limit)
    assert result.success, result.reason
    assert result.steps == len(env.actions) == limit
    assert result.held == limit - run_expert(env, SEED).steps


def test_success_lost_while_holding_fails_the_episode():
    env = _LosesSuccess(make_maniskill_env("panda", "PushCube", obs="state"))
    try:
        result = run_expert(env, SEED, hold_steps=4)
    finally:
        env.close()
    assert not result.success
    assert result.reason.startswith("success lost while holding [after 4 of 4 hold steps")
    assert result.held == 4 and result.steps == len(env.actions)


def test_negative_hold_steps_is_refused(env):
    with pytest.raises(ValueError, match="hold_steps must be >= 0, got -1"):
        run_expert(env, SEED, hold_steps=-1)
