"""Task-state encoder (the CPU default observation): one context token per scene entity.

    TASK_STATE (B, E, 7) [x, y, z, qw, qx, qy, qz] in the robot base frame, TASK_STATE_MASK (B, E)
      -> rotation="quat":  q := q * sign(qw)  (q and -q are the same rotation)   7 values
         rotation="rot6d": q -> the first two columns of its matrix (continuous)   9 values
      -> MLP(7|9 -> hidden -> D) + entity-slot embedding (E, D)
      -> tokens (B, E, D), mask (B, E)

With ``include_tcp`` the TCP pose (TCP_POSE, (B, 7), base frame) is one more token: it is
the end-effector pose, the same quantity KTC canonicalises, not a joint value.

It never sees PROPRIO (joint positions/velocities), so the mapping it learns is about the
scene, not about one robot's kinematics. Unlike the pretrained vision/language encoders
it is NOT frozen: there is no pretrained model of ManiSkill task states, so it is trained
from scratch together with the perceiver (a frozen random MLP would only lose information).
"""

from __future__ import annotations

import torch
from torch import nn

from motif_rl import keys
from motif_rl.canonical import quat_to_rot6d
from motif_rl.geometry import normalize_quat
from motif_rl.nn import make_mlp

ROTATION_WIDTH = {"quat": 4, "rot6d": 6}  # values per pose orientation


def canonical_quaternion_sign(pose: torch.Tensor) -> torch.Tensor:
    """(..., 7) poses with each quaternion flipped so that qw >= 0."""
    sign = torch.where(pose[..., 3:4] < 0, -1.0, 1.0)
    return torch.cat([pose[..., :3], pose[..., 3:] * sign], dim=-1)


def pose_features(pose: torch.Tensor, rotation: str = "quat") -> torch.Tensor:
    """(..., 7) poses -> (..., 3 + 4) sign-canonical quaternions or (..., 3 + 6) rot6d.

    A quaternion flipped to qw >= 0 jumps from q to -q where qw crosses 0 (a TCP pointing
    straight down has qw ~ 0); rot6d is continuous there. A zero (padding) quaternion maps to
    the identity's rot6d.
    """
    if rotation == "quat":
        return canonical_quaternion_sign(pose)
    if rotation == "rot6d":
        return torch.cat([pose[..., :3], quat_to_rot6d(normalize_quat(pose[..., 3:]))], dim=-1)
    raise ValueError(f"rotation must be one of {tuple(ROTATION_WIDTH)}, got {rotation!r}")


class TaskStateEncoder(nn.Module):
    """``forward(task_state (B, E, 7), mask (B, E)[, tcp_pose (B, 7)])
    -> (tokens (B, E[+1], D), mask)``."""

    frozen = False

    def __init__(
        self,
        out_dim: int,
        hidden_dim: int = 128,
        num_entities: int = 3,
        include_tcp: bool = False,
        rotation: str = "quat",
    ):
        super().__init__()
        if rotation not in ROTATION_WIDTH:
            raise ValueError(f"rotation must be one of {tuple(ROTATION_WIDTH)}, got {rotation!r}")
        self.out_dim, self.include_tcp, self.rotation = out_dim, include_tcp, rotation
        self.in_keys = [keys.TASK_STATE, keys.TASK_STATE_MASK] + (
            [keys.TCP_POSE] if include_tcp else []
        )
        self.mlp = make_mlp(3 + ROTATION_WIDTH[rotation], out_dim, hidden_dim, depth=2)
        self.slot = nn.Parameter(
            torch.randn(num_entities + int(include_tcp), out_dim) * 0.02
        )  # which entity / TCP

    def forward(
        self, task_state: torch.Tensor, mask: torch.Tensor, tcp_pose: torch.Tensor | None = None
    ):
        if (
            task_state.dim() != 3
            or task_state.shape[-1] != 7
            or task_state.shape[1] + int(self.include_tcp) != self.slot.shape[0]
        ):
            raise ValueError(
                f"task_state must be (B, {self.slot.shape[0] - int(self.include_tcp)}, 7) poses, "
                f"got {tuple(task_state.shape)}"
            )
        poses, mask = task_state, mask.bool()
        if self.include_tcp:
            poses = torch.cat([poses, tcp_pose[:, None, :]], dim=1)  # (B, E + 1, 7)
            mask = torch.cat([mask, mask.new_ones(mask.shape[0], 1)], dim=1)
        tokens = self.mlp(pose_features(poses.float(), self.rotation)) + self.slot  # (B, E[+1], D)
        return tokens, mask

    def identity(self) -> dict:
        return {
            "kind": "state",
            "trained": True,
            "include_tcp": self.include_tcp,
            "inputs": list(self.in_keys),
        }
