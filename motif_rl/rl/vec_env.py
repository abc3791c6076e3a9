"""``BatchedResidualVecEnv``: the residual MDP over ONE batched env (ManiSkill's GPU sim), as an SB3 VecEnv.

With ``num_envs = N > 1`` the pair's env is ``make_env(robot, task, num_envs=N)``: ManiSkill's
``physx_cuda`` sim stepping N episodes in one process, behind the same TorchRL
``ManiSkillWrapper`` (+ ``InitTracker``) as :class:`motif_rl.rl.env.ResidualEnv`. One SB3 step::

    r (N, A) in [-1, 1]  --combine(base (N, A), r)-->  a (N, A)  --env.step-->  next (N, ...)
    done rows:  terminal_observation = flat(final obs, base actor on a copy of those rows)
                torchrl's maybe_reset: "_reset" = done -> those rows reset, is_init True there only
    base actor(td), once, batched (B = N): a chunking actor re-plans only where is_init
                (MultiStepActorWrapper keeps one chunk queue per row), the others continue theirs
    -> obs (N, D) float32, rewards (N,), dones (N,), infos [N dicts]

Each row follows ``ResidualEnv``'s MDP (same observation layout, residual map, reward,
``terminated`` vs ``truncated``); infos carry ``terminal_observation`` and
``TimeLimit.truncated`` as SB3's ``DummyVecEnv`` writes them, and SB3's ``VecMonitor`` adds
the episode statistics. Episode seeds: a full reset (every row done together, as at the time
limit with ``ignore_terminations``) seeds rows ``s .. s+N-1 < EVAL_SEED_OFFSET``; a partial
reset is not seeded (ManiSkill 3.0.1 replaces its whole per-env seed array with a list given
for a partial reset), so those rows draw their layouts from ManiSkill's own RNG.

Not ManiSkill's ``ManiSkillSB3VectorEnv``: it steps the raw ManiSkill env with the policy's
action and flat ManiSkill observations, while here the base actor sits between the policy and
the sim (its proposal is part of the observation and of the executed action) and reads the
TorchRL TensorDict (chunk queue, ``is_init``); it also puts all N running returns in every
row's ``info["episode"]`` at every step, which SB3's episode logging does not expect.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnv
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.envs.utils import step_mdp

from motif_rl import keys
from motif_rl.rl.base import BaseActor
from motif_rl.rl.config import require_gpu_sim
from motif_rl.rl.env import make_residual_action, observation_layout
from motif_rl.seeds import EVAL_SEED_OFFSET


class BatchedResidualVecEnv(VecEnv):
    """SB3 VecEnv of N residual envs backed by one batched TorchRL env; observation (D,), action (A,) per row.

    Args:
        robot, task: the target pair.
        policy: base policy spec for ``load_policy`` (checkpoint dir or "hold"), ignored if ``actor`` is given.
        num_envs: N >= 2 envs in ManiSkill's GPU sim (needs CUDA); ignored if ``env`` is given.
        alpha: residual scale, a number or one per action dim (normalised action space).
        reward: "normalized_dense" or "sparse".
        ignore_terminations: success does not end an episode (each runs to the time limit).
        actor: an already built TorchRL base actor (tests).
        env: an already built batched TorchRL env with ``make_env``'s keys, ``embodiment`` and
            ``pair_spec`` (tests pass a fake one; default ``make_env(robot, task, num_envs=N)``).
    """

    def __init__(
        self,
        robot: str,
        task: str,
        policy: str = "hold",
        *,
        num_envs: int | None = None,
        alpha=0.1,
        reward: str = "normalized_dense",
        ignore_terminations: bool = True,
        actor=None,
        env=None,
    ):
        from motif_rl.eval.policies import load_policy

        if env is None:
            if num_envs is None or num_envs < 2:
                raise ValueError(
                    f"BatchedResidualVecEnv needs num_envs >= 2 (got {num_envs}); one env is motif_rl.rl.env.ResidualEnv"
                )
            require_gpu_sim(num_envs, "num_envs", "and workers=N for N SubprocVecEnv processes")
            from motif_rl.envs import make_env

            env = make_env(
                robot,
                task,
                num_envs=num_envs,
                reward_mode=reward,
                ignore_terminations=ignore_terminations,
            )
        if len(env.batch_size) != 1:
            raise ValueError(
                f"the batched env must have batch_size [N], got {list(env.batch_size)}"
            )
        self.robot, self.task = robot, task
        self.pair_env = env
        self._env = TransformedEnv(env, InitTracker())
        self.device = env.device
        base = actor if actor is not None else load_policy(policy, robot, self._env)
        self.base = BaseActor(base.to(self.device) if isinstance(base, torch.nn.Module) else base)
        self.residual_action = make_residual_action(
            self._env, alpha
        )  # on the CPU, as ResidualEnv's (checkpoints)
        self._action_map = copy.deepcopy(self.residual_action).to(self.device)  # where the sim is
        self.layout = observation_layout(env, self.base)
        self.max_episode_steps = env.pair_spec.max_episode_steps
        A = self.layout.action_dim
        self.num_envs, self.render_mode = (
            int(env.batch_size[0]),
            None,
        )  # read by VecEnv.__init__ (through get_attr)
        super().__init__(
            self.num_envs,
            gym.spaces.Box(-np.inf, np.inf, (self.layout.dim,), dtype=np.float32),
            gym.spaces.Box(-1.0, 1.0, (A,), dtype=np.float32),
        )
        self._rng = np.random.default_rng()
        self._td = None
        self._base_action = None  # (N, A) on the env's device
        self._residual = None
        self.last_action = (
            None  # the env actions executed at the last step (N, A), for tests and logs
        )

    # -- helpers -----------------------------------------------------------------------
    def _flat(self, td) -> tuple[torch.Tensor, torch.Tensor]:
        """Run the base actor on ``td`` (in place); return (flat observation (B, D), base action (B, A))."""
        action, phase = self.base.propose(td)
        return self.layout.flatten(td, self._action_map.normalize(action), phase), action.clone()

    def _observe(self) -> np.ndarray:
        obs, self._base_action = self._flat(self._td)
        return obs.cpu().numpy().astype(np.float32)

    def _draw_seed(self) -> int:
        """First seed of a full reset: rows get s, s+1, ..., all below EVAL_SEED_OFFSET."""
        return int(self._rng.integers(0, EVAL_SEED_OFFSET - self.num_envs + 1))

    @property
    def base_action(self) -> np.ndarray:
        """The base actor's actions for the current observations (N, A)."""
        return self._base_action.cpu().numpy()

    # -- SB3 VecEnv API -----------------------------------------------------------------
    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the training episode seeds (used from the next reset on)."""
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._rng = np.random.default_rng(seed)
        return [seed + i for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        self._env.set_seed(self._draw_seed())
        self._td = self._env.reset()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._observe()

    def step_async(self, actions: np.ndarray) -> None:
        self._residual = actions

    def step_wait(self):
        if self._td is None:
            raise RuntimeError("BatchedResidualVecEnv.step() before reset()")
        N = self.num_envs
        residual = torch.as_tensor(
            np.asarray(self._residual, dtype=np.float32), device=self.device
        ).reshape(N, -1)
        env_action = self._action_map.combine(self._base_action, residual)
        self.last_action = env_action.cpu().numpy()
        self._td.set(keys.ACTION, env_action)
        td = self._env.step(self._td)
        nxt = td.get("next")
        reward = nxt.get(keys.REWARD).reshape(N).float().cpu().numpy()
        terminated = nxt.get(keys.TERMINATED).reshape(N)
        truncated = nxt.get(keys.TRUNCATED).reshape(N) & ~terminated
        done = terminated | truncated
        success = nxt.get(keys.SUCCESS).reshape(N, -1).any(-1).cpu().numpy()
        success_once = nxt.get(keys.SUCCESS_ONCE).reshape(N, -1).any(-1).cpu().numpy()
        truncated_np, done_np = truncated.cpu().numpy(), done.cpu().numpy()
        infos: list[dict[str, Any]] = [
            {
                "success": bool(success[i]),
                "success_once": bool(success_once[i]),
                "TimeLimit.truncated": bool(truncated_np[i]),
            }
            for i in range(N)
        ]
        td = step_mdp(td, keep_other=True, exclude_action=True)
        if done_np.any():
            rows = done.nonzero().squeeze(-1)
            # SB3 bootstraps a truncated row from its final observation: its base action is computed on a copy
            # of the row (the copy's chunk state is dropped; the reset below re-plans that row anyway).
            final, _ = self._flat(td[rows])
            final = final.cpu().numpy().astype(np.float32)
            for j, i in enumerate(rows.tolist()):
                infos[i]["terminal_observation"] = final[j]
                infos[i]["is_success"] = infos[i][
                    "success_once"
                ]  # SB3 logs rollout/success_rate from this
            if done_np.all():
                self._env.set_seed(
                    self._draw_seed()
                )  # a full reset: fresh training seeds (see the module docstring)
            td = self._env.maybe_reset(
                td
            )  # "_reset" = done: only those rows reset; is_init marks them
        self._td = td
        return self._observe(), reward, done_np, infos

    def close(self) -> None:
        if getattr(self, "_env", None) is not None and not self._env.is_closed:
            self._env.close()

    # The N rows share one env object: attributes and methods are the batch's, repeated per index.
    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices=None, **method_kwargs
    ) -> list[Any]:
        result = getattr(self, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))
