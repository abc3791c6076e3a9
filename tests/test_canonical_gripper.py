"""KTC's optional gripper channel: per-robot mapping to [-1, 1], the 9 pose values untouched."""

import pytest
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.canonical import KTCTransform, gripper_state, gripper_tables
from motif_rl.data.buffer import padded_dims
from motif_rl.embodiment import get_embodiment, list_embodiments


def _window(B=3, H=32, seed=0):
    """Poses (B, H, 7), zero-padded raw actions (B, H, A_max) ramping each robot's gripper
    command from open to closed, robot ids (B,) = 0..B-1."""
    g = torch.Generator().manual_seed(seed)
    pos = torch.randn(B, H, 3, generator=g).cumsum(1) * 0.01
    quat = torch.nn.functional.normalize(
        torch.tensor([1.0, 0, 0, 0]) + 0.1 * torch.randn(B, H, 4, generator=g), dim=-1
    )
    rid = torch.arange(B)
    actions = torch.zeros(B, H, padded_dims()[1])
    for b, robot in enumerate(list_embodiments()[:B]):
        spec = get_embodiment(robot)
        ramp = torch.linspace(spec.gripper_open, spec.gripper_closed, H)
        actions[b, :, : spec.num_arm_joints] = torch.randn(H, spec.num_arm_joints, generator=g)
        actions[b, :, spec.action_dim - 1] = ramp
    return torch.cat((pos, quat), -1), actions, rid


def test_gripper_state_is_plus_one_open_minus_one_closed_for_every_robot():
    index, values = gripper_tables()
    for r, robot in enumerate(list_embodiments()):
        spec = get_embodiment(robot)
        assert int(index[r]) == spec.action_dim - 1
        o, c = spec.gripper_open, spec.gripper_closed
        got = gripper_state(torch.tensor([o, c, (o + c) / 2, c + 2 * (c - o)]), o, c)
        assert got.tolist() == pytest.approx([1.0, -1.0, 0.0, -1.0])  # beyond closed: clamped
    # xArm6 commands in its own units (0 = open, 0.81 = closed) land on the same scale
    assert gripper_state(torch.tensor(0.0), 0.0, 0.81).item() == pytest.approx(1.0)


@pytest.mark.parametrize("enabled", [True, False])
def test_channel_is_appended_in_range_and_leaves_the_nine_pose_values_alone(enabled):
    poses, actions, rid = _window()
    plain = KTCTransform(enabled=enabled).canonicalize(poses, rid)
    ktc = KTCTransform(enabled=enabled, gripper_channel=True)
    out = ktc.canonicalize(poses, rid, actions)
    assert plain.shape == (3, 32, 9) and out.shape == (3, 32, 10)
    assert torch.equal(out[..., :9], plain)
    grip = out[..., 9]
    assert grip.min() >= -1.0 and grip.max() <= 1.0
    # each robot's ramp from open to closed reads +1 -> -1 whatever its command units
    assert torch.allclose(grip, torch.linspace(1.0, -1.0, 32).expand(3, 32), atol=1e-6)
    td = ktc(TensorDict({keys.TCP_POSE: poses, keys.ROBOT_ID: rid, keys.ACTION: actions}, [3]))
    assert torch.equal(td[keys.POSE_WINDOW], out)  # as a TensorDict transform too


def test_channel_without_actions_names_the_key():
    poses, actions, rid = _window()
    ktc = KTCTransform(gripper_channel=True)
    with pytest.raises(ValueError, match="tokenizer.model.gripper_channel=true needs"):
        ktc.canonicalize(poses, rid)
    with pytest.raises(ValueError, match="commanded actions"):
        ktc.canonicalize(poses, rid, actions[:, :5])
