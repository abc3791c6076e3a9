"""Small batched rigid-transform helpers on raw poses ``[x, y, z, qw, qx, qy, qz]``.

Plain torch on purpose: ManiSkill's ``Pose.__mul__`` builds several objects per call and
dominated the per-step cost of the observation (measured: ~40% of a state step).
"""

from __future__ import annotations

import torch


def quat_multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a * b`` of quaternions (..., 4), [w, x, y, z]."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        dim=-1,
    )


def quat_conjugate(q: torch.Tensor) -> torch.Tensor:
    """Inverse of unit quaternions (..., 4)."""
    return q * q.new_tensor([1.0, -1.0, -1.0, -1.0])


def normalize_quat(q: torch.Tensor) -> torch.Tensor:
    """Quaternions (..., 4) scaled to unit length (a zero quaternion stays zero)."""
    return q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) [w, x, y, z] (not normalised
    here: see :func:`normalize_quat`)."""
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        (
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ),
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)


def poses_in_frame(poses: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
    """Express world poses (B, N, 7) in the frame of world poses ``frame`` (B, 7)."""
    rot_t = quat_to_matrix(frame[:, 3:]).transpose(-1, -2)  # (B, 3, 3) world -> frame
    p = torch.einsum("bij,bnj->bni", rot_t, poses[..., :3] - frame[:, None, :3])
    q = quat_multiply(quat_conjugate(frame[:, None, 3:]), poses[..., 3:])
    return torch.cat((p, q), dim=-1)
