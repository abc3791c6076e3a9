"""``ResidualMDP``: the residual RL step over one TorchRL env of B rows (both training envs use it).

One step (the base actor proposed ``base_t`` for observation ``o_t`` already)::

    a_t      = base_t + alpha * r_t * (high - low) / 2      (motif_rl.residual.spaces)
    o_t+1    = env.step(a_t)                                (the pair's TorchRL env + InitTracker)
    base_t+1 = base actor(o_t+1)                            -> part of the next observation
    obs      = [proprio | tcp_pose | task_state | base, normalised | chunk phase?]   (B, D)
    reward   = the env's reward (ManiSkill's normalised dense reward, or sparse success)
    terminated / truncated kept apart (truncated excludes terminated), so SB3 bootstraps
    through the time limit

The base actor's chunk queue lives in the TensorDict, which is carried from step to step with
``step_mdp(keep_other=True)`` and re-planned where ``is_init`` is set (after a reset).
``ResidualEnv`` (gymnasium, B = 1) and ``BatchedResidualVecEnv`` (SB3 VecEnv, B = N) add how
episodes are seeded and reset.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.envs.utils import step_mdp

from motif_rl import keys
from motif_rl.eval.policies import load_policy
from motif_rl.residual.base import BaseActor
from motif_rl.residual.spaces import ObservationLayout, ResidualAction


@dataclass(frozen=True)
class JointOffsetBound:
    """The residual's bound in radians for the arm joints (the gripper, the last dim, keeps
    ``alpha``): alpha_i = joint_offset_rad / half-range_i. A bound in the normalised space moves a
    joint by alpha x its half range, which differs between robots (xArm6 joints span 4 pi,
    Panda's 1.5-2.9 rad) and between the joints of one robot."""

    alpha: tuple[float, ...]  # (A,) the normalised alpha (its last entry: the gripper's)
    joint_offset_rad: float

    def resolve(self, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
        alpha = torch.as_tensor(self.alpha, dtype=torch.float32).clone()
        half = (high - low).float() / 2
        alpha[:-1] = self.joint_offset_rad / half[:-1]
        return alpha


def make_residual_action(env, alpha: list[float] | float | JointOffsetBound) -> ResidualAction:
    """ResidualAction from a TorchRL env's action bounds (B, A) and alpha (a number, A numbers,
    or a :class:`JointOffsetBound`)."""
    spec = env.action_spec
    low, high = (
        spec.space.low.reshape(-1, spec.shape[-1])[0].float().cpu(),
        spec.space.high.reshape(-1, spec.shape[-1])[0].float().cpu(),
    )
    if isinstance(alpha, JointOffsetBound):
        alpha = alpha.resolve(low, high)
    alpha = torch.as_tensor(alpha, dtype=torch.float32).expand(spec.shape[-1]).clone()
    return ResidualAction(low, high, alpha)


def observation_layout(env, base: BaseActor) -> ObservationLayout:
    """The flat observation layout of a pair's env with this base actor."""
    return ObservationLayout(
        proprio_dim=env.embodiment.proprio_dim,
        num_entities=len(env.pair_spec.entities),
        action_dim=env.action_spec.shape[-1],
        phase=base.has_phase,
    )


@dataclass
class StepOutcome:
    """What one step gave, per row: reward (B,) float32, success flags (B,) bool (numpy), and
    terminated / truncated (B,) bool tensors on the env's device."""

    reward: np.ndarray
    terminated: torch.Tensor
    truncated: torch.Tensor
    success: np.ndarray
    success_once: np.ndarray

    @classmethod
    def from_next(cls, nxt: TensorDictBase, rows: int) -> StepOutcome:
        """The outcome of a step from its ``"next"`` TensorDict of ``rows`` rows."""
        terminated = nxt.get(keys.TERMINATED).reshape(rows)
        return cls(
            reward=nxt.get(keys.REWARD).reshape(rows).float().cpu().numpy(),
            terminated=terminated,
            truncated=nxt.get(keys.TRUNCATED).reshape(rows) & ~terminated,
            success=nxt.get(keys.SUCCESS).reshape(rows, -1).any(-1).cpu().numpy(),
            success_once=nxt.get(keys.SUCCESS_ONCE).reshape(rows, -1).any(-1).cpu().numpy(),
        )


class ResidualMDP:
    """The residual MDP over a (B,)-batched TorchRL env.

    Args:
        env: the pair's TorchRL env with ``make_env``'s keys, ``embodiment`` and ``pair_spec``.
        robot: the target robot.
        policy: base policy spec for ``motif_rl.eval.policies.load_policy`` (checkpoint dir or
            "hold"), ignored if ``actor`` is given.
        actor: an already built TorchRL base actor (tests).
        alpha: residual scale, a number or one per action dim (normalised action space).
        base_test_time: the base policy's test-time settings (``{"policy.actor.n_action_steps":
            12}``, ``motif_rl.rl.base_settings``), passed to ``load_policy``; None / {}: the
            checkpoint's own.

    ``residual_action`` lives on the CPU (it goes into checkpoints), ``action_map`` is its copy
    on the env's device. ``td`` is the current TensorDict, ``base_action`` (B, A) the base
    actor's proposal for it, ``last_action`` (B, A) the env actions of the last step.
    """

    def __init__(
        self,
        env,
        robot: str,
        policy: str = "hold",
        *,
        actor=None,
        alpha=0.1,
        base_test_time: Mapping[str, Any] | None = None,
    ):
        self.pair_env = env
        self.env = TransformedEnv(env, InitTracker())
        self.device = env.device
        base = (
            actor
            if actor is not None
            else load_policy(policy, robot, self.env, dict(base_test_time or {}))
        )
        self.base = BaseActor(base.to(self.device) if isinstance(base, torch.nn.Module) else base)
        self.residual_action = make_residual_action(self.env, alpha)
        self.action_map = copy.deepcopy(self.residual_action).to(self.device)
        self.layout = observation_layout(env, self.base)
        self.max_episode_steps = env.pair_spec.max_episode_steps
        self.num_rows = int(env.batch_size[0])
        self.td: TensorDictBase | None = None
        self.base_action: torch.Tensor | None = None
        self.last_action: np.ndarray | None = None

    def flat(self, td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """Run the base actor on ``td`` (in place); return (flat observation (B, D), base
        action (B, A))."""
        action, phase = self.base.propose(td)
        return self.layout.flatten(td, self.action_map.normalize(action), phase), action.clone()

    def observe(self) -> np.ndarray:
        """The base actor proposes for ``td``; returns the observation (B, D) float32."""
        obs, self.base_action = self.flat(self.td)
        return obs.cpu().numpy().astype(np.float32)

    def reset(self, seed: int) -> np.ndarray:
        """Reset every row (rows seeded ``seed, seed+1, ...``); returns the observation."""
        self.env.set_seed(seed)
        self.td = self.env.reset()
        return self.observe()

    def step(self, residual) -> StepOutcome:
        """Execute base + alpha-scaled ``residual`` (B, A) in [-1, 1]; ``td`` moves on to the
        next step (not reset, not yet observed)."""
        B = self.num_rows
        r = torch.as_tensor(np.asarray(residual, dtype=np.float32), device=self.device)
        env_action = self.action_map.combine(self.base_action, r.reshape(B, -1))
        self.last_action = env_action.cpu().numpy()
        self.td.set(keys.ACTION, env_action)
        td = self.env.step(self.td)
        outcome = StepOutcome.from_next(td.get("next"), B)
        self.td = step_mdp(td, keep_other=True, exclude_action=True)
        return outcome

    def reset_done(self, seed: int | None = None) -> None:
        """Reset the rows whose episode ended at the last step (torchrl's ``maybe_reset``:
        ``"_reset"`` = done, ``is_init`` marks them), seeding them first if ``seed`` is given."""
        if seed is not None:
            self.env.set_seed(seed)
        self.td = self.env.maybe_reset(self.td)

    def close(self) -> None:
        if not self.env.is_closed:
            self.env.close()
