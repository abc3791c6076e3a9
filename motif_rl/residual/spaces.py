"""What the residual sees and how its output becomes an env action.

Observation (one flat float vector, the same in the training env and in the TorchRL actor)::

    [ proprio (2J) | tcp_pose (7) | task_state of the n real entities (n*7)
      | base action, normalised (A)? | chunk phase (1)? ]

(a noise-space policy, ``motif_rl.residual.noise``, decides before the base acts: no base
action, no phase)

Action: a residual r in [-1, 1]^A, scaled per dim by alpha in the robot's normalised action
space (the env's joint-limit bounds give the scale) and added to the base action::

    a = base + alpha * r * (high - low) / 2,  clamped to [min(low, base), max(high, base)]

The clamp keeps the residual from pushing an action past the bounds while leaving the base
action itself untouched (r = 0 gives exactly the base action, even where the base lies
outside the bounds and the controller clips it).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from tensordict import TensorDictBase

from motif_rl import keys


@dataclass(frozen=True)
class ObservationLayout:
    """Sizes of the residual's flat observation."""

    # Proprio size 2J ([qpos, qvel]).
    proprio_dim: int
    # Real task entities n (rows of TASK_STATE that the pair uses).
    num_entities: int
    # Action size A.
    action_dim: int
    # Whether the base actor executes chunks and the observation ends with the chunk phase.
    phase: bool
    # Whether the observation holds the base action (False: a noise-space policy's, which
    # decides before the base acts; checkpoints written before the field existed: True).
    base_action: bool = True

    @property
    def dim(self) -> int:
        base = self.action_dim if self.base_action else 0
        return self.proprio_dim + 7 + 7 * self.num_entities + base + int(self.phase)

    def flatten(
        self,
        td: TensorDictBase,
        base_action_normalized: torch.Tensor | None,
        phase: torch.Tensor | None,
    ) -> torch.Tensor:
        """(B, D) observation from a (B,)-batched TensorDict, the base action (B, A) in [-1, 1]
        (None without ``base_action``) and the phase (B, 1)."""
        parts = [
            td.get(keys.PROPRIO).float(),
            td.get(keys.TCP_POSE).float(),
            td.get(keys.TASK_STATE)[..., : self.num_entities, :].flatten(-2).float(),
        ]
        if self.base_action:
            if base_action_normalized is None:
                raise ValueError("this layout holds the base action, but none was given")
            parts.append(base_action_normalized.float())
        if self.phase:
            if phase is None:
                raise ValueError(
                    "this layout ends with the chunk phase, but the base actor gave none"
                )
            parts.append(phase.float())
        return torch.cat(parts, dim=-1)

    def to_dict(self) -> dict:
        return asdict(self)


class ResidualAction(torch.nn.Module):
    """Bounds + per-dim alpha: normalises base actions and adds a scaled residual.

    Buffers: low, high, alpha (A,)."""

    def __init__(self, low: torch.Tensor, high: torch.Tensor, alpha: torch.Tensor):
        super().__init__()
        low, high, alpha = (
            torch.as_tensor(x, dtype=torch.float32).reshape(-1) for x in (low, high, alpha)
        )
        if not (low.shape == high.shape == alpha.shape):
            raise ValueError(
                f"low {tuple(low.shape)}, high {tuple(high.shape)} and alpha "
                f"{tuple(alpha.shape)} must all be (A,)"
            )
        if not bool((high > low).all()):
            raise ValueError("the action bounds must satisfy high > low in every dim")
        if not bool((alpha > 0).all()):
            raise ValueError(f"alpha must be > 0 in every dim, got {alpha.tolist()}")
        self.register_buffer("low", low)
        self.register_buffer("high", high)
        self.register_buffer("alpha", alpha)

    @property
    def action_dim(self) -> int:
        return self.low.numel()

    def normalize(self, action: torch.Tensor) -> torch.Tensor:
        """(..., A) env action -> the normalised space, [-1, 1] inside the bounds."""
        return 2 * (action - self.low) / (self.high - self.low) - 1

    def checkpoint_tensors(self) -> dict[str, torch.Tensor]:
        """The refined checkpoint's normalization.safetensors entries."""
        return {"action_low": self.low, "action_high": self.high, "alpha": self.alpha}

    def combine(self, base: torch.Tensor, residual: torch.Tensor) -> torch.Tensor:
        """(..., A) base action + alpha-scaled residual (clipped to [-1, 1] first) -> env action
        (..., A)."""
        delta = self.alpha * residual.to(base.dtype).clamp(-1, 1) * (self.high - self.low) / 2
        lo, hi = torch.minimum(self.low, base), torch.maximum(self.high, base)
        return torch.clamp(base + delta, lo, hi)
