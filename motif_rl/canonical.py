"""Kinematic trajectory canonicalisation (KTC): TCP windows in the frame of their first pose.

A window of H TCP poses ``[x, y, z, qw, qx, qy, qz]`` (robot base frame, quaternion
scalar-first as in ManiSkill/SAPIEN) becomes H canonical 9-D vectors::

    p_i' = R_0^T (p_i - p_0) / s          position in the first pose's frame, / workspace scale
    R_i' = R_0^T R_i                       rotation relative to the first pose
    out_i = [p_i' (3), R_i'[:, 0] (3), R_i'[:, 1] (3)]

The rotation uses the continuous 6D representation of Zhou et al. (CVPR 2019): the first
two *columns* of the rotation matrix, column 0 then column 1 (:func:`rot6d_to_matrix`
recovers the matrix by Gram-Schmidt). ``s`` is the robot's
:attr:`~motif_rl.embodiment.EmbodimentSpec.workspace_scale`. The first step of every
canonical window is therefore ``[0, 0, 0, 1, 0, 0, 0, 1, 0]``.

Approach-axis alignment (our choice, the paper does not say): robots name their TCP axes
differently (Panda/xArm6 approach along the TCP z axis, WidowX AI along x), so the same
downward motion would read as +z for one and +x for the other in the first-pose frame.
With ``align_approach_axis`` (default on) each TCP frame is first rotated by a fixed
per-robot rotation ``A`` that maps the robot's approach axis onto z (``R_i <- R_i A``),
so canonical windows of different robots share one TCP convention.

With ``relative=False`` (the paper's "w/o KTC" ablation) the output is the absolute pose:
``[p_i / s, rot6d(R_i)]`` in the base frame (alignment still applies).

Optional gripper channel (``KTCTransform(gripper_channel=True)``, set by
``tokenizer.model.gripper_channel``): a 10th value per step, the commanded gripper action of
that row mapped per robot to [-1, 1] (+1 = the spec's ``gripper_open``, -1 =
``gripper_closed``; :func:`gripper_state`). It is absolute, not relative to the first step
(a window held closed and one held open must differ); the 9 pose values are unchanged.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs.transforms import Transform

from motif_rl import keys
from motif_rl.geometry import normalize_quat, quat_to_matrix

CANONICAL_DIM = 9  # [position (3), rot6d (6)]; the optional gripper channel makes it 10


# -- rotations ---------------------------------------------------------------------
def matrix_to_quat(m: torch.Tensor) -> torch.Tensor:
    """Quaternions (..., 4) [qw, qx, qy, qz] with qw >= 0 of rotation matrices (..., 3, 3)."""
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # Four candidate magnitudes; pick the numerically largest per element (Shepperd's method).
    cand = torch.stack(
        (1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22), -1
    )
    best = cand.argmax(-1, keepdim=True)
    r = cand.gather(-1, best).clamp_min(1e-12).sqrt() * 2  # (..., 1) = 4 * |largest component|
    # Candidate quaternion k assumes component k is the largest (r = 4 * that component).
    c0 = torch.stack(
        (
            r[..., 0] / 4,
            (m[..., 2, 1] - m[..., 1, 2]) / r[..., 0],
            (m[..., 0, 2] - m[..., 2, 0]) / r[..., 0],
            (m[..., 1, 0] - m[..., 0, 1]) / r[..., 0],
        ),
        -1,
    )
    c1 = torch.stack(
        (
            (m[..., 2, 1] - m[..., 1, 2]) / r[..., 0],
            r[..., 0] / 4,
            (m[..., 0, 1] + m[..., 1, 0]) / r[..., 0],
            (m[..., 0, 2] + m[..., 2, 0]) / r[..., 0],
        ),
        -1,
    )
    c2 = torch.stack(
        (
            (m[..., 0, 2] - m[..., 2, 0]) / r[..., 0],
            (m[..., 0, 1] + m[..., 1, 0]) / r[..., 0],
            r[..., 0] / 4,
            (m[..., 1, 2] + m[..., 2, 1]) / r[..., 0],
        ),
        -1,
    )
    c3 = torch.stack(
        (
            (m[..., 1, 0] - m[..., 0, 1]) / r[..., 0],
            (m[..., 0, 2] + m[..., 2, 0]) / r[..., 0],
            (m[..., 1, 2] + m[..., 2, 1]) / r[..., 0],
            r[..., 0] / 4,
        ),
        -1,
    )
    q = (
        torch.stack((c0, c1, c2, c3), -2)
        .gather(-2, best[..., None].expand(*best.shape[:-1], 1, 4))
        .squeeze(-2)
    )
    q = q / q.norm(dim=-1, keepdim=True)
    return torch.where(q[..., :1] < 0, -q, q)


def matrix_to_rot6d(m: torch.Tensor) -> torch.Tensor:
    """6D rotation (..., 6): the first two columns of ``m`` (..., 3, 3), column 0 first."""
    return torch.cat((m[..., :, 0], m[..., :, 1]), dim=-1)


def rot6d_to_matrix(r: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) from 6D vectors (..., 6) by Gram-Schmidt."""
    a, b = r[..., :3], r[..., 3:]
    c0 = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    b = b - (c0 * b).sum(-1, keepdim=True) * c0
    c1 = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    c2 = torch.cross(c0, c1, dim=-1)
    return torch.stack((c0, c1, c2), dim=-1)


def approach_alignment(axis: str) -> torch.Tensor:
    """Fixed rotation ``A`` (3, 3) with ``A @ e_z = e_axis``: right-multiplying a TCP frame by it
    makes the frame's z axis the robot's approach axis."""
    c, s = math.cos(math.pi / 2), math.sin(math.pi / 2)
    if axis == "z":
        return torch.eye(3)
    if axis == "x":  # +90 deg about y: z -> x
        return torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    if axis == "y":  # -90 deg about x: z -> y
        return torch.tensor([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])
    raise ValueError(f"approach axis must be 'x', 'y' or 'z', got {axis!r}")


# -- KTC -------------------------------------------------------------------------------
def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors (..., 3) by unit quaternions (..., 4)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def quat_to_rot6d(q: torch.Tensor) -> torch.Tensor:
    """6D rotation (..., 6) = first two columns of the matrix of unit quaternions (..., 4)."""
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        (
            1 - 2 * (y * y + z * z),
            2 * (x * y + w * z),
            2 * (x * z - w * y),
            2 * (x * y - w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z + w * x),
        ),
        dim=-1,
    )


def canonicalize_window(
    poses: torch.Tensor,
    scale: torch.Tensor | float,
    *,
    alignment: torch.Tensor | None = None,
    relative: bool = True,
) -> torch.Tensor:
    """KTC of TCP windows (pure function; quaternion arithmetic, no 3x3 matmuls: ~10x faster).

    Args:
        poses: (..., H, 7) TCP poses [x, y, z, qw, qx, qy, qz] in the robot base frame.
        scale: workspace scale (metres), a float or a tensor broadcastable to ``poses.shape[:-2]``.
        alignment: optional (..., 4) quaternion of the per-robot TCP alignment ``A``
            (:func:`approach_alignment_quat`; see the module docstring).
        relative: True = KTC (first-pose frame); False = absolute base frame ("w/o KTC").

    Returns:
        (..., H, 9): [position / scale (3), rot6d (6)].
    """
    if poses.shape[-1] != 7:
        raise ValueError(
            f"poses must end in 7 values [x,y,z,qw,qx,qy,qz], got shape {tuple(poses.shape)}"
        )
    scale = torch.as_tensor(scale, dtype=poses.dtype, device=poses.device)
    if not poses.requires_grad and poses.device.type == "cpu":
        # Same arithmetic on numpy planes: ~5x less per-op overhead than torch on small CPU batches.
        planes = poses.detach().movedim(-1, 0).contiguous().numpy()
        al = (
            None
            if alignment is None
            else alignment.detach().movedim(-1, 0).contiguous().numpy()[..., None]
        )
        inv_s = 1.0 / np.broadcast_to(scale.numpy(), poses.shape[:-2])[..., None]
        return torch.from_numpy(np.stack(_ktc_planes(planes, al, inv_s, relative, np.sqrt), -1))
    al = None if alignment is None else alignment.movedim(-1, 0).unsqueeze(-1)
    inv_s = 1.0 / scale.expand(poses.shape[:-2]).unsqueeze(-1)
    return torch.stack(_ktc_planes(poses.movedim(-1, 0), al, inv_s, relative, torch.sqrt), -1)


def _ktc_planes(planes, al, inv_s, relative: bool, sqrt):
    """KTC on component planes (7, ..., H) (torch or numpy): returns the 9 output planes."""
    px, py, pz, w, x, y, z = planes
    inv_n = 1.0 / sqrt(w * w + x * x + y * y + z * z + 1e-24)
    w, x, y, z = w * inv_n, x * inv_n, y * inv_n, z * inv_n
    if al is not None:  # q <- q * a  (R_i A)
        aw, ax, ay, az = al
        w, x, y, z = (
            w * aw - x * ax - y * ay - z * az,
            w * ax + x * aw + y * az - z * ay,
            w * ay - x * az + y * aw + z * ax,
            w * az + x * ay - y * ax + z * aw,
        )
    if relative:
        # conj(q_0): rotates base-frame vectors into the first pose's frame (R_0^T).
        cw, cx, cy, cz = w[..., :1], -x[..., :1], -y[..., :1], -z[..., :1]
        vx, vy, vz = px - px[..., :1], py - py[..., :1], pz - pz[..., :1]
        tx, ty, tz = 2 * (cy * vz - cz * vy), 2 * (cz * vx - cx * vz), 2 * (cx * vy - cy * vx)
        px, py, pz = (
            vx + cw * tx + (cy * tz - cz * ty),
            vy + cw * ty + (cz * tx - cx * tz),
            vz + cw * tz + (cx * ty - cy * tx),
        )
        w, x, y, z = (
            cw * w - cx * x - cy * y - cz * z,
            cw * x + cx * w + cy * z - cz * y,
            cw * y - cx * z + cy * w + cz * x,
            cw * z + cx * y - cy * x + cz * w,
        )
    return (
        px * inv_s,
        py * inv_s,
        pz * inv_s,
        1 - 2 * (y * y + z * z),
        2 * (x * y + w * z),
        2 * (x * z - w * y),  # column 0 of R
        2 * (x * y - w * z),
        1 - 2 * (x * x + z * z),
        2 * (y * z + w * x),  # column 1 of R
    )


def decanonicalize_window(
    window: torch.Tensor,
    first_pose: torch.Tensor,
    scale: torch.Tensor | float,
    *,
    alignment: torch.Tensor | None = None,
    relative: bool = True,
) -> torch.Tensor:
    """Inverse of :func:`canonicalize_window`: (..., H, 9) + first pose (..., 7) -> poses
    (..., H, 7).

    ``alignment`` is the same (..., 4) quaternion given to :func:`canonicalize_window`."""
    if alignment is not None:
        alignment = quat_to_matrix(normalize_quat(alignment))
    scale = torch.as_tensor(scale, dtype=window.dtype, device=window.device)
    pos = window[..., :3] * scale.reshape(*scale.shape, 1, 1)
    rot = rot6d_to_matrix(window[..., 3:])
    if relative:
        rot0 = quat_to_matrix(normalize_quat(first_pose[..., 3:]))
        if alignment is not None:
            rot0 = rot0 @ alignment
        rot0 = rot0.unsqueeze(-3)  # (..., 1, 3, 3)
        pos = (rot0 @ pos.unsqueeze(-1)).squeeze(-1) + first_pose[..., None, :3]
        rot = rot0 @ rot
    if alignment is not None:
        rot = rot @ alignment.transpose(-1, -2).unsqueeze(-3)
    return torch.cat((pos, matrix_to_quat(rot)), dim=-1)


def approach_alignment_quat(axis: str) -> torch.Tensor:
    """Quaternion (4,) of :func:`approach_alignment`."""
    return matrix_to_quat(approach_alignment(axis))


def embodiment_tables(
    robots: list[str] | None = None, *, align_approach_axis: bool = True
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-robot KTC constants indexed by ``robot_id``: scales (R,) and alignment quaternions
    (R, 4)."""
    from motif_rl.embodiment import get_embodiment, list_embodiments

    robots = robots or list_embodiments()
    specs = [get_embodiment(r) for r in robots]
    scales = torch.tensor([s.workspace_scale for s in specs], dtype=torch.float32)
    if align_approach_axis:
        align = torch.stack([approach_alignment_quat(s.approach_axis) for s in specs])
    else:
        align = torch.tensor([1.0, 0.0, 0.0, 0.0]).expand(len(specs), 4).clone()
    return scales, align


def gripper_state(
    command: torch.Tensor, open_value: torch.Tensor | float, closed_value: torch.Tensor | float
) -> torch.Tensor:
    """Gripper commands (...) -> [-1, 1]: +1 at ``open_value``, -1 at ``closed_value``, linear
    in between, clamped (robots' command units differ: Panda -1..1, xArm6 0.81 closed..0 open)."""
    return (2 * (command - closed_value) / (open_value - closed_value) - 1).clamp(-1.0, 1.0)


def gripper_tables(robots: list[str] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-robot gripper constants indexed by ``robot_id``: the action index of the gripper
    command (R,) (the last entry of the robot's action) and its (open, closed) values (R, 2)."""
    from motif_rl.embodiment import get_embodiment, list_embodiments

    specs = [get_embodiment(r) for r in robots or list_embodiments()]
    index = torch.tensor([s.action_dim - 1 for s in specs], dtype=torch.long)
    values = torch.tensor([[s.gripper_open, s.gripper_closed] for s in specs], dtype=torch.float32)
    return index, values


class KTCTransform(Transform):
    """TensorDict transform: raw TCP windows -> :data:`~motif_rl.keys.POSE_WINDOW`.

    Reads ``in_key`` (B, H, 7) and :data:`~motif_rl.keys.ROBOT_ID` (B,) (+ the raw actions
    :data:`~motif_rl.keys.ACTION` (B, H, A) with the gripper channel), writes ``out_key``
    (B, H, 9), or (B, H, 10) with the gripper channel. Works as a replay-buffer transform
    (``rb.append_transform(KTCTransform())``) or called directly on a batch.

    Args:
        enabled: False = the "w/o KTC" ablation (absolute pose / scale).
        align_approach_axis: rotate each robot's TCP frame so its approach axis is z.
        gripper_channel: append :func:`gripper_state` of each step's commanded gripper action.
        in_key: key of the raw window; out_key: key of the canonical window.
    """

    def __init__(
        self,
        *,
        enabled: bool = True,
        align_approach_axis: bool = True,
        gripper_channel: bool = False,
        in_key: str = keys.TCP_POSE,
        out_key: str = keys.POSE_WINDOW,
    ):
        in_keys = [in_key, keys.ROBOT_ID] + ([keys.ACTION] if gripper_channel else [])
        super().__init__(in_keys=in_keys, out_keys=[out_key])
        self.enabled, self.gripper_channel = enabled, gripper_channel
        scales, align = embodiment_tables(align_approach_axis=align_approach_axis)
        self.register_buffer("scales", scales)
        self.register_buffer("alignments", align)
        if gripper_channel:
            index, values = gripper_tables()
            self.register_buffer("gripper_index", index, persistent=False)
            self.register_buffer("gripper_values", values, persistent=False)

    def canonicalize(
        self, poses: torch.Tensor, robot_id: torch.Tensor, actions: torch.Tensor | None = None
    ) -> torch.Tensor:
        """(B, H, 7) poses + (B,) robot ids -> (B, H, 9); with the gripper channel also the raw
        actions (B, H, A) of the same rows (each robot's own layout, zero-padded past its
        dims) -> (B, H, 10)."""
        robot_id = robot_id.long()
        out = canonicalize_window(
            poses, self.scales[robot_id], alignment=self.alignments[robot_id], relative=self.enabled
        )
        if not self.gripper_channel:
            return out
        if actions is None or actions.shape[:-1] != poses.shape[:-1]:
            raise ValueError(
                "tokenizer.model.gripper_channel=true needs the commanded actions of the window's "
                f"rows, shape {tuple(poses.shape[:-1])} + (A,), got "
                f"{None if actions is None else tuple(actions.shape)}"
            )
        index = self.gripper_index[robot_id].reshape(-1, 1, 1).expand(*actions.shape[:-1], 1)
        command = actions.gather(-1, index).squeeze(-1)  # (B, H)
        values = self.gripper_values[robot_id][:, None, :]  # (B, 1, 2)
        state = gripper_state(command.to(out.dtype), values[..., 0], values[..., 1])
        return torch.cat((out, state[..., None]), -1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raw = [tensordict.get(k) for k in self.in_keys]
        tensordict.set(self.out_keys[0], self.canonicalize(*raw))
        return tensordict

    _call = forward
