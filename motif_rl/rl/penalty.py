"""``ResidualPenalty``: the training reward minus ``coef * mean(r**2)`` of the residual taken.

    reward_t = env reward_t - coef * mean_i r_t,i^2      (r_t in [-1, 1]^A, the policy's output)

An SB3 ``VecEnvWrapper`` around the training VecEnv (outside its Monitor / VecMonitor, so the
learning curve and the evaluations keep the env's own reward). It gives the critic a direct,
action-dependent cost for moving away from the base: without it an untrained critic's gradient
drives the residual's mean to arbitrary corners of the alpha box within a few thousand updates
and the base's successes are lost (docs/results-residual.md). SB3 has no such wrapper; it is the
action-magnitude term of residual RL recipes, kept out of the MDP so it stays switchable.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper


class ResidualPenalty(VecEnvWrapper):
    """Subtract ``coef * mean(r**2)`` (per env row) from each step's reward."""

    def __init__(self, venv, coef: float):
        super().__init__(venv)
        if coef < 0:
            raise ValueError(f"residual_penalty must be >= 0, got {coef}")
        self.coef = float(coef)
        self._actions: np.ndarray | None = None

    def reset(self):
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        penalty = self.coef * np.mean(self._actions**2, axis=1)
        return obs, rewards - penalty.astype(rewards.dtype), dones, infos
