"""``ResidualEnv``: the residual MDP (``motif_rl.rl.mdp``) as the gymnasium env of one CPU sim.

    reset(seed=s)  -> the episode seed drawn from the env's np_random, below
                      ``motif_rl.seeds.EVAL_SEED_OFFSET`` (evaluation layouts are never trained
                      on); ``options={"episode_seed": k}`` sets it
    step(r (A,))   -> obs (D,) float32, reward, terminated, truncated, info

It does not reset itself: SB3's ``DummyVecEnv`` / ``SubprocVecEnv`` (``workers`` processes)
call ``reset`` when an episode ends, and ``Monitor`` records it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from motif_rl.rl.mdp import ResidualMDP
from motif_rl.seeds import EVAL_SEED_OFFSET


def draw_episode_seed(np_random: np.random.Generator, options: dict | None) -> int:
    """``options["episode_seed"]`` if given, else a seed below ``EVAL_SEED_OFFSET`` drawn from the
    env's ``np_random`` (training never sees an evaluation layout)."""
    episode_seed = (options or {}).get("episode_seed")
    if episode_seed is None:
        episode_seed = np_random.integers(0, EVAL_SEED_OFFSET)
    return int(episode_seed)


class ResidualEnv(gym.Env):
    """Gymnasium env: observation (D,) float32, action = residual in [-1, 1]^A.

    Args:
        robot, task: the target pair.
        policy: base policy spec for ``motif_rl.eval.policies.load_policy`` (checkpoint dir or
            "hold"), ignored if ``actor`` is given.
        alpha: residual scale, a number or one per action dim (normalised action space).
        reward: "normalized_dense" or "sparse".
        ignore_terminations: success does not end the episode (it runs to the time limit).
        actor: an already built TorchRL base actor (tests).
        base_test_time: the base policy's test-time settings (dotted keys, typed), or None.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        robot: str,
        task: str,
        policy: str = "hold",
        *,
        alpha=0.1,
        reward: str = "normalized_dense",
        ignore_terminations: bool = True,
        actor=None,
        base_test_time=None,
    ):
        super().__init__()
        from motif_rl.envs import make_env

        self.robot, self.task = robot, task
        pair_env = make_env(
            robot, task, reward_mode=reward, ignore_terminations=ignore_terminations
        )
        self.mdp = ResidualMDP(
            pair_env, robot, policy, actor=actor, alpha=alpha, base_test_time=base_test_time
        )
        self.pair_env, self.base, self.layout = pair_env, self.mdp.base, self.mdp.layout
        self.residual_action = self.mdp.residual_action
        self.max_episode_steps = self.mdp.max_episode_steps
        A = self.layout.action_dim
        self.action_space = gym.spaces.Box(-1.0, 1.0, (A,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, (self.layout.dim,), dtype=np.float32
        )

    @property
    def base_action(self) -> np.ndarray:
        """The base actor's action for the current observation (A,)."""
        return self.mdp.base_action[0].cpu().numpy()

    @property
    def last_action(self) -> np.ndarray | None:
        """The env action executed at the last step (A,), for tests and logs."""
        return None if self.mdp.last_action is None else self.mdp.last_action[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = draw_episode_seed(self.np_random, options)
        obs = self.mdp.reset(episode_seed)
        return obs[0], {"episode_seed": episode_seed}

    def step(self, action):
        if self.mdp.td is None:
            raise RuntimeError("ResidualEnv.step() before reset()")
        out = self.mdp.step(action)
        terminated, truncated = bool(out.terminated[0]), bool(out.truncated[0])
        info = {"success": bool(out.success[0]), "success_once": bool(out.success_once[0])}
        obs = self.mdp.observe()  # also at the last step: SB3 bootstraps from it when truncated
        if terminated or truncated:
            info["is_success"] = info["success_once"]  # SB3 logs rollout/success_rate from this
        return obs[0], float(out.reward[0]), terminated, truncated, info

    def close(self):
        if getattr(self, "mdp", None) is not None:
            self.mdp.close()
