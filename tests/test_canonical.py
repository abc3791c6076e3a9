"""KTC: identity on the first pose, invariance to start pose / robot up to scale, ablation
switch."""

import math

import pytest
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.canonical import (
    KTCTransform,
    approach_alignment,
    approach_alignment_quat,
    canonicalize_window,
    decanonicalize_window,
    matrix_to_quat,
    matrix_to_rot6d,
    rot6d_to_matrix,
)
from motif_rl.embodiment import get_embodiment, robot_index
from motif_rl.geometry import quat_to_matrix

IDENTITY9 = torch.tensor([0.0, 0, 0, 1, 0, 0, 0, 1, 0])


def random_quat(*shape, gen=None):
    q = torch.randn(*shape, 4, generator=gen, dtype=torch.float64)
    return q / q.norm(dim=-1, keepdim=True)


def random_motion(n=32, gen=None):
    """A smooth-ish random TCP path (n, 7) in some frame."""
    steps = torch.randn(n, 3, generator=gen, dtype=torch.float64).cumsum(0) * 0.01
    q = random_quat(gen=gen)
    dq = [q]
    for _ in range(n - 1):
        small = torch.cat(
            (
                torch.ones(1, dtype=torch.float64),
                0.05 * torch.randn(3, generator=gen, dtype=torch.float64),
            )
        )
        dq.append(matrix_to_quat(quat_to_matrix(dq[-1]) @ quat_to_matrix(small / small.norm())))
    return torch.cat((steps, torch.stack(dq)), -1)


def transform(motion, rot, trans, scale=1.0):
    """Apply the rigid motion (rot, trans) and a uniform position scale to poses (n, 7)."""
    pos = (rot @ motion[:, :3].T).T * scale + trans
    q = matrix_to_quat(rot @ quat_to_matrix(motion[:, 3:]))
    return torch.cat((pos, q), -1)


def test_rotation_helpers_round_trip():
    q = random_quat(500, gen=torch.Generator().manual_seed(0))
    q = torch.where(q[:, :1] < 0, -q, q)
    m = quat_to_matrix(q)
    assert torch.allclose(matrix_to_quat(m), q, atol=1e-6)
    assert torch.allclose(rot6d_to_matrix(matrix_to_rot6d(m)), m, atol=1e-6)
    for axis, e in (("x", 0), ("y", 1), ("z", 2)):
        a = approach_alignment(axis)
        assert torch.allclose(a @ torch.tensor([0.0, 0, 1]), torch.eye(3)[e], atol=1e-6)
        assert torch.allclose(torch.linalg.det(a), torch.tensor(1.0))


def test_identity_on_first_pose():
    poses = random_motion(gen=torch.Generator().manual_seed(1))[None].float()
    out = canonicalize_window(poses, 0.9)
    assert out.shape == (1, 32, 9)
    assert torch.allclose(out[0, 0], IDENTITY9, atol=1e-6)


def test_matches_matrix_reference():
    """The quaternion implementation equals R_0^T (p - p_0) / s and R_0^T R_i written with
    matrices."""
    g = torch.Generator().manual_seed(2)
    poses = random_motion(gen=g)
    out = canonicalize_window(poses, 1.7)
    r = quat_to_matrix(poses[:, 3:])
    ref_p = (r[0].T @ (poses[:, :3] - poses[0, :3]).T).T / 1.7
    ref_r = matrix_to_rot6d(r[0].T @ r)
    assert torch.allclose(out, torch.cat((ref_p, ref_r), -1), atol=1e-9)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_invariant_to_start_pose_and_scale(seed):
    """The same motion from two start poses and two robots (scales) -> the same canonical window."""
    g = torch.Generator().manual_seed(seed)
    motion = random_motion(gen=g)
    rot_a, rot_b = quat_to_matrix(random_quat(gen=g)), quat_to_matrix(random_quat(gen=g))
    s_a, s_b = (
        1.2,
        0.7,
    )  # two robots with different workspace scales execute the motion scaled by their size
    a = transform(motion, rot_a, torch.tensor([0.3, -0.1, 0.2], dtype=torch.float64), s_a)
    b = transform(motion, rot_b, torch.tensor([-0.5, 0.4, 0.05], dtype=torch.float64), s_b)
    ca, cb = canonicalize_window(a, s_a), canonicalize_window(b, s_b)
    assert torch.allclose(ca, cb, atol=1e-9)
    # ... and it is really a change: without KTC the windows differ.
    assert not torch.allclose(
        canonicalize_window(a, s_a, relative=False),
        canonicalize_window(b, s_b, relative=False),
        atol=1e-3,
    )


def test_alignment_makes_robots_with_different_tcp_axes_agree():
    """Panda approaches along TCP z, WidowX AI along x: with alignment a downward push reads the
    same."""
    g = torch.Generator().manual_seed(6)
    motion = random_motion(gen=g)
    a_x = approach_alignment("x").double()
    # The WidowX TCP frame is the Panda one turned by A^T (its x axis = Panda's z axis).
    widow = torch.cat((motion[:, :3], matrix_to_quat(quat_to_matrix(motion[:, 3:]) @ a_x.T)), -1)
    panda_c = canonicalize_window(motion, 1.0, alignment=approach_alignment_quat("z").double())
    widow_c = canonicalize_window(widow, 1.0, alignment=approach_alignment_quat("x").double())
    assert torch.allclose(panda_c, widow_c, atol=1e-6)
    assert not torch.allclose(canonicalize_window(widow, 1.0), panda_c, atol=1e-3)


def test_ablation_is_absolute_pose_over_scale():
    poses = random_motion(gen=torch.Generator().manual_seed(7))
    out = canonicalize_window(poses, 2.0, relative=False)
    assert torch.allclose(out[:, :3], poses[:, :3] / 2.0)
    assert torch.allclose(out[:, 3:], matrix_to_rot6d(quat_to_matrix(poses[:, 3:])), atol=1e-9)


@pytest.mark.parametrize("relative", [True, False])
def test_decanonicalize_inverts(relative):
    g = torch.Generator().manual_seed(8)
    poses = random_motion(gen=g)
    poses[:, 3:] = torch.where(poses[:, 3:4] < 0, -poses[:, 3:], poses[:, 3:])
    align = approach_alignment_quat("x").double()
    c = canonicalize_window(poses, 0.8, alignment=align, relative=relative)
    back = decanonicalize_window(c, poses[0], 0.8, alignment=align, relative=relative)
    assert torch.allclose(back, poses, atol=1e-6)


def test_transform_uses_each_robots_scale():
    g = torch.Generator().manual_seed(9)
    motion = random_motion(gen=g).float()
    panda, xarm = get_embodiment("panda"), get_embodiment("xarm6")
    a = transform(
        motion.double(),
        torch.eye(3, dtype=torch.float64),
        torch.zeros(3, dtype=torch.float64),
        panda.workspace_scale,
    ).float()
    b = transform(
        motion.double(),
        quat_to_matrix(random_quat(gen=g)),
        torch.ones(3, dtype=torch.float64),
        xarm.workspace_scale,
    ).float()
    td = TensorDict(
        {
            keys.TCP_POSE: torch.stack((a, b)),
            keys.ROBOT_ID: torch.tensor([robot_index("panda"), robot_index("xarm6")]),
        },
        [2],
    )
    out = KTCTransform()(td)[keys.POSE_WINDOW]
    assert out.shape == (2, 32, 9)
    assert torch.allclose(out[0], out[1], atol=1e-4)
    off = KTCTransform(enabled=False)(td.clone())[keys.POSE_WINDOW]
    assert torch.allclose(off[0, :, :3], a[:, :3] / panda.workspace_scale, atol=1e-6)
    assert not math.isclose(panda.workspace_scale, xarm.workspace_scale)


def test_bad_shape_is_rejected():
    with pytest.raises(ValueError, match="7 values"):
        canonicalize_window(torch.zeros(2, 5, 6), 1.0)
