"""Per-embodiment min/max normalisation of proprioception and actions to [-1, 1].

Choice: min/max (as diffusion_policy does for actions), not mean/std: joint targets are
bounded, and the binary gripper command maps to exactly -1/+1 instead of to odd z-scores.
Per robot and per dim::

    x_n = 2 * (x - low) / (high - low) - 1          (high - low < 1e-6: x_n = x - mid, see below)

A dim whose range is degenerate (constant, or a padding dim past the robot's own dims)
uses half-range 1 around its centre, so it round-trips exactly. Robots with no data keep
low = -1, high = 1 (identity). Tables are indexed by ``robot_id`` (registry order) and
padded to the widest robot, matching the padded tensors in the replay buffer.

Stats are computed once per dataset (:func:`compute_stats`, stored in the cache) and
serialise to JSON (:meth:`NormalizationStats.to_json`) or to a flat tensor dict for
safetensors (:meth:`NormalizationStats.state_dict`). :func:`observation_stats` gives the same
per-robot min/max for the flat state observation [TCP pose, task state] (masked entity rows
left out), which the Diffusion Policy baseline normalises too.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import torch
from torch import nn

MIN_RANGE = 1e-6


class EmbodimentNormalizer(nn.Module):
    """Applies / inverts per-robot min/max scaling: ``normalize(x, robot_id)``, ``denormalize``.

    Buffers ``low``/``high`` (R, D) travel with the module's ``state_dict``. ``x`` is
    (B, ..., D) and ``robot_id`` (B,).
    """

    def __init__(self, low: torch.Tensor, high: torch.Tensor):
        super().__init__()
        if low.shape != high.shape or low.ndim != 2:
            raise ValueError(
                f"low/high must both be (R, D), got {tuple(low.shape)} and {tuple(high.shape)}"
            )
        if (high < low).any():
            raise ValueError("normalisation stats have high < low")
        self.register_buffer("low", low.float().clone())
        self.register_buffer("high", high.float().clone())

    def _center_half(self, robot_id: torch.Tensor, ndim: int) -> tuple[torch.Tensor, torch.Tensor]:
        lo, hi = self.low[robot_id.long()], self.high[robot_id.long()]  # (B, D)
        half = (hi - lo) / 2
        half = torch.where(half < MIN_RANGE / 2, torch.ones_like(half), half)
        shape = (lo.shape[0],) + (1,) * (ndim - 2) + (lo.shape[1],)
        return ((hi + lo) / 2).reshape(shape), half.reshape(shape)

    def normalize(self, x: torch.Tensor, robot_id: torch.Tensor) -> torch.Tensor:
        center, half = self._center_half(robot_id, x.ndim)
        return (x - center) / half

    def denormalize(self, x: torch.Tensor, robot_id: torch.Tensor) -> torch.Tensor:
        center, half = self._center_half(robot_id, x.ndim)
        return x * half + center

    def forward(self, x: torch.Tensor, robot_id: torch.Tensor) -> torch.Tensor:
        return self.normalize(x, robot_id)


@dataclass
class NormalizationStats:
    """Min/max tables for proprio (R, P_max) and actions (R, A_max), rows = registry robots."""

    robots: list[str]  # robot names, row i = robot_id i
    proprio_low: torch.Tensor
    proprio_high: torch.Tensor
    action_low: torch.Tensor
    action_high: torch.Tensor

    def proprio_normalizer(self) -> EmbodimentNormalizer:
        return EmbodimentNormalizer(self.proprio_low, self.proprio_high)

    def action_normalizer(self) -> EmbodimentNormalizer:
        return EmbodimentNormalizer(self.action_low, self.action_high)

    def state_dict(self) -> dict[str, torch.Tensor]:
        """Flat tensors for ``safetensors.torch.save_file`` (robot names go in the JSON config)."""
        return {
            f"normalization.{k}": getattr(self, k).contiguous()
            for k in ("proprio_low", "proprio_high", "action_low", "action_high")
        }

    @classmethod
    def from_state_dict(
        cls, robots: list[str], state: dict[str, torch.Tensor]
    ) -> NormalizationStats:
        return cls(
            robots=list(robots),
            **{
                k: state[f"normalization.{k}"]
                for k in ("proprio_low", "proprio_high", "action_low", "action_high")
            },
        )

    def to_json(self) -> str:
        return json.dumps(
            {
                "method": "minmax",
                "robots": self.robots,
                **{
                    k: getattr(self, k).tolist()
                    for k in ("proprio_low", "proprio_high", "action_low", "action_high")
                },
            }
        )

    @classmethod
    def from_json(cls, text: str) -> NormalizationStats:
        d = json.loads(text)
        if d.get("method") != "minmax":
            raise ValueError(
                f"unknown normalisation method {d.get('method')!r} (expected 'minmax')"
            )
        return cls(
            robots=d["robots"],
            **{
                k: torch.tensor(d[k], dtype=torch.float32)
                for k in ("proprio_low", "proprio_high", "action_low", "action_high")
            },
        )


def _minmax_per_robot(
    x: torch.Tensor, robot_id: torch.Tensor, num_robots: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-robot min/max over rows of ``x`` (N, D); robots without rows get -1 / 1."""
    low = -torch.ones(num_robots, x.shape[1])
    high = torch.ones(num_robots, x.shape[1])
    for r in range(num_robots):
        rows = x[robot_id == r]
        if rows.shape[0]:
            low[r], high[r] = rows.min(0).values, rows.max(0).values
    return low, high


def compute_stats(
    proprio: torch.Tensor, action: torch.Tensor, robot_id: torch.Tensor, robots: list[str]
) -> NormalizationStats:
    """Stats from padded per-step tensors: proprio (N, P_max), action (N, A_max), robot_id (N,)."""
    p_lo, p_hi = _minmax_per_robot(proprio.float(), robot_id, len(robots))
    a_lo, a_hi = _minmax_per_robot(action.float(), robot_id, len(robots))
    return NormalizationStats(
        robots=list(robots), proprio_low=p_lo, proprio_high=p_hi, action_low=a_lo, action_high=a_hi
    )


def masked_minmax_per_robot(
    x: torch.Tensor, valid: torch.Tensor, robot_id: torch.Tensor, num_robots: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-robot, per-dim min/max of ``x`` (N, D) over the entries where ``valid`` (N, D) is
    True; a (robot, dim) without a valid entry keeps -1 / 1 (the identity range)."""
    x, valid = x.float(), valid.bool().expand_as(x)
    low = -torch.ones(num_robots, x.shape[1])
    high = torch.ones(num_robots, x.shape[1])
    for r in range(num_robots):
        rows, ok = x[robot_id == r], valid[robot_id == r]
        seen = ok.any(0)
        if bool(seen.any()):
            lo = torch.where(ok, rows, torch.full_like(rows, float("inf"))).min(0).values
            hi = torch.where(ok, rows, torch.full_like(rows, float("-inf"))).max(0).values
            low[r] = torch.where(seen, lo, low[r])
            high[r] = torch.where(seen, hi, high[r])
    return low, high


def observation_stats(
    tcp_pose: torch.Tensor,
    task_state: torch.Tensor,
    task_state_mask: torch.Tensor,
    robot_id: torch.Tensor,
    num_robots: int,
) -> EmbodimentNormalizer:
    """Min/max normaliser of the flat state observation [TCP pose (7), task state (E x 7)] per
    robot (R, 7 + 7E), from per-step tensors tcp_pose (N, 7), task_state (N, E, 7),
    task_state_mask (N, E), robot_id (N,); masked entity rows are left out (the Diffusion Policy
    baseline normalises its observation history with it)."""
    N, E = task_state_mask.shape
    flat = torch.cat([tcp_pose.reshape(N, 7), task_state.reshape(N, E * 7)], dim=1)
    valid = torch.cat(
        [
            torch.ones(N, 7, dtype=torch.bool),
            task_state_mask.bool()[:, :, None].expand(N, E, 7).reshape(N, E * 7),
        ],
        dim=1,
    )
    return EmbodimentNormalizer(*masked_minmax_per_robot(flat, valid, robot_id.long(), num_robots))
