import math

import torch

from motif_rl.geometry import (
    normalize_quat,
    poses_in_frame,
    quat_conjugate,
    quat_multiply,
    quat_to_matrix,
)


def _quat_z(angle: float) -> torch.Tensor:
    return torch.tensor([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def test_quat_to_matrix_rotates_x_to_y_for_90_degrees_about_z():
    rot = quat_to_matrix(_quat_z(math.pi / 2))
    torch.testing.assert_close(rot @ torch.tensor([1.0, 0.0, 0.0]), torch.tensor([0.0, 1.0, 0.0]))


def test_multiply_by_conjugate_is_identity():
    q = torch.nn.functional.normalize(torch.randn(5, 4), dim=-1)
    torch.testing.assert_close(
        quat_multiply(q, quat_conjugate(q)), torch.tensor([1.0, 0, 0, 0]).expand(5, 4)
    )


def test_poses_in_frame_matches_matrix_inverse():
    frame = torch.cat([torch.tensor([[0.3, -0.2, 0.1]]), _quat_z(0.7)[None]], dim=-1)
    poses = torch.cat(
        [torch.randn(1, 4, 3), torch.nn.functional.normalize(torch.randn(1, 4, 4), dim=-1)], dim=-1
    )
    local = poses_in_frame(poses, frame)
    rot = quat_to_matrix(frame[0, 3:])
    expected_p = (poses[0, :, :3] - frame[0, :3]) @ rot  # R^T (p - t), row-vector form
    torch.testing.assert_close(local[0, :, :3], expected_p)
    # Rotations compose back: R_frame @ R_local == R_world.
    torch.testing.assert_close(
        rot @ quat_to_matrix(local[0, :, 3:]), quat_to_matrix(poses[0, :, 3:]), atol=1e-5, rtol=1e-5
    )


def test_normalize_quat_makes_scaled_quaternions_give_the_same_rotation():
    q = torch.nn.functional.normalize(torch.randn(5, 4, dtype=torch.float64), dim=-1)
    torch.testing.assert_close(quat_to_matrix(normalize_quat(3.0 * q)), quat_to_matrix(q))
