"""``ResidualEnv``: the gymnasium env SB3 trains the residual in.

One step (the base actor proposed ``base_t`` for observation ``o_t`` already)::

    a_t      = base_t + alpha * r_t * (high - low) / 2          (motif_rl.rl.spaces.ResidualAction)
    o_t+1    = env.step(a_t)                                    (make_env: the pair's TorchRL env + InitTracker)
    base_t+1 = base actor(o_t+1)                                 -> part of the next observation
    reward   = ManiSkill's normalised dense reward, or sparse success
    terminated / truncated kept apart (gymnasium API), so SB3 bootstraps through the time limit

The base actor's chunk queue lives in the TensorDict and is reset with the episode
(``is_init`` from InitTracker). Each training episode gets its own ManiSkill episode seed,
drawn below ``motif_rl.seeds.EVAL_SEED_OFFSET`` so that evaluation layouts are never trained on.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.envs.utils import step_mdp

from motif_rl import keys
from motif_rl.rl.base import BaseActor
from motif_rl.rl.spaces import ObservationLayout, ResidualAction
from motif_rl.seeds import EVAL_SEED_OFFSET


def make_residual_action(env, alpha: list[float] | float) -> ResidualAction:
    """ResidualAction from a TorchRL env's action bounds (B, A) and alpha (a number or A numbers)."""
    spec = env.action_spec
    low, high = (
        spec.space.low.reshape(-1, spec.shape[-1])[0],
        spec.space.high.reshape(-1, spec.shape[-1])[0],
    )
    alpha = torch.as_tensor(alpha, dtype=torch.float32).expand(spec.shape[-1]).clone()
    return ResidualAction(low.float().cpu(), high.float().cpu(), alpha)


def observation_layout(env, base: BaseActor) -> ObservationLayout:
    """The flat observation layout of a pair's env with this base actor."""
    return ObservationLayout(
        proprio_dim=env.embodiment.proprio_dim,
        num_entities=len(env.pair_spec.entities),
        action_dim=env.action_spec.shape[-1],
        phase=base.has_phase,
    )


class ResidualEnv(gym.Env):
    """Gymnasium env: observation (D,) float32, action = residual in [-1, 1]^A.

    Args:
        robot, task: the target pair.
        policy: base policy spec for ``motif_rl.eval.policies.load_policy`` (checkpoint dir or "hold"),
            ignored if ``actor`` is given.
        alpha: residual scale, a number or one per action dim (normalised action space).
        reward: "normalized_dense" or "sparse".
        ignore_terminations: success does not end the episode (it runs to the time limit).
        actor: an already built TorchRL base actor (tests).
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
    ):
        super().__init__()
        from motif_rl.envs import make_env
        from motif_rl.eval.policies import load_policy

        self.robot, self.task = robot, task
        self.pair_env = make_env(
            robot, task, reward_mode=reward, ignore_terminations=ignore_terminations
        )
        self._env = TransformedEnv(self.pair_env, InitTracker())
        self.base = BaseActor(actor if actor is not None else load_policy(policy, robot, self._env))
        self.residual_action = make_residual_action(self._env, alpha)
        self.layout = observation_layout(self.pair_env, self.base)
        self.max_episode_steps = self.pair_env.pair_spec.max_episode_steps
        A = self.layout.action_dim
        self.action_space = gym.spaces.Box(-1.0, 1.0, (A,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, (self.layout.dim,), dtype=np.float32
        )
        self._td = None
        self._base_action = None
        self._obs = None
        self.last_action = None  # the env action executed at the last step (A,), for tests and logs

    # -- helpers -----------------------------------------------------------------------
    def _observe(self) -> np.ndarray:
        """Let the base actor propose for the current TensorDict; return the flat observation."""
        action, phase = self.base.propose(self._td)
        self._base_action = action.clone()
        obs = self.layout.flatten(self._td, self.residual_action.normalize(action), phase)
        return obs[0].cpu().numpy().astype(np.float32)

    @property
    def base_action(self) -> np.ndarray:
        """The base actor's action for the current observation (A,)."""
        return self._base_action[0].cpu().numpy()

    # -- gymnasium API ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = (options or {}).get("episode_seed")
        if episode_seed is None:
            episode_seed = int(self.np_random.integers(0, EVAL_SEED_OFFSET))
        self._env.set_seed(int(episode_seed))
        self._td = self._env.reset()
        return self._observe(), {"episode_seed": int(episode_seed)}

    def step(self, action):
        if self._td is None:
            raise RuntimeError("ResidualEnv.step() before reset()")
        residual = torch.as_tensor(np.asarray(action, dtype=np.float32)).reshape(1, -1)
        env_action = self.residual_action.combine(self._base_action, residual)
        self.last_action = env_action[0].cpu().numpy()
        self._td.set(keys.ACTION, env_action)
        self._td = self._env.step(self._td)
        nxt = self._td.get("next")
        reward = float(nxt.get(keys.REWARD).reshape(-1)[0])
        terminated = bool(nxt.get(keys.TERMINATED).reshape(-1)[0])
        truncated = bool(nxt.get(keys.TRUNCATED).reshape(-1)[0]) and not terminated
        info = {
            "success": bool(nxt.get(keys.SUCCESS).any()),
            "success_once": bool(nxt.get(keys.SUCCESS_ONCE).any()),
        }
        self._td = step_mdp(self._td, keep_other=True, exclude_action=True)
        obs = (
            self._observe()
        )  # also at the last step: SB3 bootstraps from the truncated observation
        if terminated or truncated:
            info["is_success"] = info["success_once"]  # SB3 logs rollout/success_rate from this
        return obs, reward, terminated, truncated, info

    def close(self):
        if getattr(self, "_env", None) is not None and not self._env.is_closed:
            self._env.close()
