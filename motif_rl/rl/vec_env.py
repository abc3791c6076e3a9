"""``BatchedResidualVecEnv``: the residual MDP (``motif_rl.rl.mdp``) over ONE batched env, as an
SB3 VecEnv.

With ``num_envs = N > 1`` the pair's env is ``make_env(robot, task, num_envs=N)``: ManiSkill's
``physx_cuda`` sim stepping N episodes in one process, behind the same TorchRL
``ManiSkillWrapper`` (+ ``InitTracker``) as :class:`motif_rl.rl.env.ResidualEnv`. One SB3 step::

    r (N, A) in [-1, 1]  --combine(base (N, A), r)-->  a (N, A)  --env.step-->  next (N, ...)
    done rows:  terminal_observation = flat(final obs, base actor on a copy of those rows)
                torchrl's maybe_reset: "_reset" = done -> those rows reset, is_init True there
    base actor(td), once, batched (B = N): a chunking actor re-plans only where is_init
                (MultiStepActorWrapper keeps one chunk queue per row), the others continue theirs
    -> obs (N, D) float32, rewards (N,), dones (N,), infos [N dicts]

Each row follows the same MDP as ``ResidualEnv`` (one ``ResidualMDP`` step); infos carry
``terminal_observation`` and ``TimeLimit.truncated`` as SB3's ``DummyVecEnv`` writes them, and
SB3's ``VecMonitor`` adds the episode statistics. Episode seeds: a full reset (every row done
together, as at the time limit with ``ignore_terminations``) seeds rows
``s .. s+N-1 < EVAL_SEED_OFFSET``; a partial reset is not seeded (ManiSkill 3.0.1 replaces its
whole per-env seed array with a list given for a partial reset), so those rows draw their
layouts from ManiSkill's own RNG.

Not ManiSkill's ``ManiSkillSB3VectorEnv``: it steps the raw ManiSkill env with the policy's
action and flat ManiSkill observations, while here the base actor sits between the policy and
the sim (its proposal is part of the observation and of the executed action) and reads the
TorchRL TensorDict (chunk queue, ``is_init``); it also puts all N running returns in every
row's ``info["episode"]`` at every step, which SB3's episode logging does not expect.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from motif_rl.config.residual import require_gpu_sim
from motif_rl.rl.mdp import ResidualMDP
from motif_rl.seeds import EVAL_SEED_OFFSET


class BatchedResidualVecEnv(VecEnv):
    """SB3 VecEnv of N residual envs backed by one batched TorchRL env; observation (D,),
    action (A,) per row.

    Args:
        robot, task: the target pair.
        policy: base policy spec for ``load_policy`` (checkpoint dir or "hold"), ignored if
            ``actor`` is given.
        num_envs: N >= 2 envs in ManiSkill's GPU sim (needs CUDA); ignored if ``env`` is given.
        alpha: residual scale, a number or one per action dim (normalised action space).
        reward: "normalized_dense" or "sparse".
        ignore_terminations: success does not end an episode (each runs to the time limit).
        actor: an already built TorchRL base actor (tests).
        env: an already built batched TorchRL env with ``make_env``'s keys, ``embodiment`` and
            ``pair_spec`` (tests pass a fake one; default ``make_env(robot, task, num_envs=N)``).
        base_test_time: the base policy's test-time settings (dotted keys, typed), or None.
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
        base_test_time=None,
    ):
        if env is None:
            if num_envs is None or num_envs < 2:
                raise ValueError(
                    f"BatchedResidualVecEnv needs num_envs >= 2 (got {num_envs}); "
                    "one env is motif_rl.rl.env.ResidualEnv"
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
        self.mdp = ResidualMDP(
            env, robot, policy, actor=actor, alpha=alpha, base_test_time=base_test_time
        )
        self.pair_env, self.device, self.base = env, self.mdp.device, self.mdp.base
        self.residual_action, self.layout = self.mdp.residual_action, self.mdp.layout
        self.max_episode_steps = self.mdp.max_episode_steps
        # read by VecEnv.__init__ (through get_attr)
        self.num_envs, self.render_mode = self.mdp.num_rows, None
        super().__init__(
            self.num_envs,
            gym.spaces.Box(-np.inf, np.inf, (self.layout.dim,), dtype=np.float32),
            gym.spaces.Box(-1.0, 1.0, (self.layout.action_dim,), dtype=np.float32),
        )
        self._rng = np.random.default_rng()
        self._residual = None

    def _draw_seed(self) -> int:
        """First seed of a full reset: rows get s, s+1, ..., all below EVAL_SEED_OFFSET."""
        return int(self._rng.integers(0, EVAL_SEED_OFFSET - self.num_envs + 1))

    @property
    def base_action(self) -> np.ndarray:
        """The base actor's actions for the current observations (N, A)."""
        return self.mdp.base_action.cpu().numpy()

    @property
    def last_action(self) -> np.ndarray | None:
        """The env actions executed at the last step (N, A), for tests and logs."""
        return self.mdp.last_action

    # -- SB3 VecEnv API -----------------------------------------------------------------
    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the training episode seeds (used from the next reset on)."""
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._rng = np.random.default_rng(seed)
        return [seed + i for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        obs = self.mdp.reset(self._draw_seed())
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._residual = actions

    def step_wait(self):
        if self.mdp.td is None:
            raise RuntimeError("BatchedResidualVecEnv.step() before reset()")
        out = self.mdp.step(self._residual)
        done = out.terminated | out.truncated
        truncated_np, done_np = out.truncated.cpu().numpy(), done.cpu().numpy()
        infos: list[dict[str, Any]] = [
            {
                "success": bool(out.success[i]),
                "success_once": bool(out.success_once[i]),
                "TimeLimit.truncated": bool(truncated_np[i]),
            }
            for i in range(self.num_envs)
        ]
        if done_np.any():
            rows = done.nonzero().squeeze(-1)
            # SB3 bootstraps a truncated row from its final observation: its base action is
            # computed on a copy of the row (the copy's chunk state is dropped; the reset below
            # re-plans that row anyway).
            final, _ = self.mdp.flat(self.mdp.td[rows])
            final = final.cpu().numpy().astype(np.float32)
            for j, i in enumerate(rows.tolist()):
                infos[i]["terminal_observation"] = final[j]
                # SB3 logs rollout/success_rate from this
                infos[i]["is_success"] = infos[i]["success_once"]
            # a full reset draws fresh training seeds (see the module docstring)
            self.mdp.reset_done(self._draw_seed() if done_np.all() else None)
        return self.mdp.observe(), out.reward, done_np, infos

    def close(self) -> None:
        if getattr(self, "mdp", None) is not None:
            self.mdp.close()

    # The N rows share one env object: attributes and methods are the batch's, repeated per
    # index.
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
