"""``SuccessBonus``: the training reward plus ``bonus`` on every step where the task is solved.

    reward_t = env reward_t + bonus * success_t          (success_t: the env's ``info["success"]``)

ManiSkill's normalised dense reward pays up to ~0.8 of its 1.0 for reaching, grasping and
hovering near the goal, and 1.0 on success: a policy that hovers earns almost what one that
succeeds does, and a residual can trade the base's brief successes for dense reward
(docs/results-residual.md). A bonus makes the success step worth ``1 + bonus``. An SB3
``VecEnvWrapper`` around the training VecEnv, outside its Monitor (curves and evaluations keep
the env's own reward), like ``motif_rl.rl.penalty.ResidualPenalty``; SB3 has no such wrapper.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper


class SuccessBonus(VecEnvWrapper):
    """Add ``bonus`` to each step's reward where ``info["success"]`` is true."""

    def __init__(self, venv, bonus: float):
        super().__init__(venv)
        if not np.isfinite(bonus) or bonus < 0:
            raise ValueError(f"success_bonus must be a finite number >= 0, got {bonus}")
        self.bonus = float(bonus)

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        missing = [i for i, info in enumerate(infos) if "success" not in info]
        if missing:
            raise KeyError(
                f"success_bonus needs info['success'] from every env; envs {missing} have none "
                "(the residual's ResidualEnv sets it: wrap that env)"
            )
        success = np.array([bool(info["success"]) for info in infos], dtype=rewards.dtype)
        return obs, rewards + self.bonus * success, dones, infos
