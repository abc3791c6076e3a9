import pytest
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.encoders.state import TaskStateEncoder, canonical_quaternion_sign


def _state(B=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    q = torch.nn.functional.normalize(torch.randn(B, 3, 4, generator=g), dim=-1)
    return torch.cat([torch.randn(B, 3, 3, generator=g), q], -1), torch.tensor(
        [[True, True, False]] * B
    )


def test_one_token_per_entity_with_the_entity_mask():
    enc = TaskStateEncoder(out_dim=12, hidden_dim=16)
    state, mask = _state()
    tokens, out_mask = enc(state, mask)
    assert tokens.shape == (4, 3, 12) and torch.equal(out_mask, mask)


def test_quaternion_sign_does_not_matter():
    enc = TaskStateEncoder(out_dim=8, hidden_dim=16)
    state, mask = _state()
    flipped = state.clone()
    flipped[..., 3:] *= -1
    assert torch.allclose(enc(state, mask)[0], enc(flipped, mask)[0], atol=1e-6)
    assert (canonical_quaternion_sign(flipped)[..., 3] >= 0).all()


def test_reads_only_task_state_never_joint_values():
    enc = TaskStateEncoder(out_dim=8, hidden_dim=16)
    assert keys.PROPRIO not in enc.in_keys and set(enc.in_keys) == {
        keys.TASK_STATE,
        keys.TASK_STATE_MASK,
    }
    from tensordict.nn import TensorDictModule

    mod = TensorDictModule(enc, in_keys=enc.in_keys, out_keys=["tok", "m"])
    state, mask = _state()
    a = mod(
        TensorDict(
            {keys.TASK_STATE: state, keys.TASK_STATE_MASK: mask, keys.PROPRIO: torch.randn(4, 24)},
            [4],
        )
    )["tok"]
    b = mod(
        TensorDict(
            {keys.TASK_STATE: state, keys.TASK_STATE_MASK: mask, keys.PROPRIO: torch.randn(4, 24)},
            [4],
        )
    )["tok"]
    assert torch.equal(a, b)


def test_tcp_token_option_and_shape_errors():
    enc = TaskStateEncoder(out_dim=8, hidden_dim=16, include_tcp=True)
    assert keys.TCP_POSE in enc.in_keys
    state, mask = _state()
    tokens, m = enc(state, mask, torch.randn(4, 7))
    assert tokens.shape == (4, 4, 8) and m[:, -1].all()
    with pytest.raises(ValueError, match="task_state must be"):
        TaskStateEncoder(out_dim=8)(torch.randn(4, 3, 6), mask)


def test_rot6d_is_continuous_where_the_sign_canonical_quaternion_jumps():
    from motif_rl.encoders.state import pose_features

    # a TCP pointing straight down (180 deg about x), tilted by +-0.01 rad about x: qw crosses 0
    def down(tilt):
        half = torch.tensor((torch.pi + tilt) / 2)
        zero = torch.zeros(())
        return torch.cat([torch.zeros(3), torch.stack([half.cos(), half.sin(), zero, zero])])

    near = torch.stack([down(0.01), down(-0.01)])
    assert near[0, 3] * near[1, 3] < 0  # qw changes sign between the two poses
    quat = pose_features(near, "quat")
    rot6d = pose_features(near, "rot6d")
    assert (quat[0] - quat[1]).abs().max() > 1.0  # the quaternion input jumps by ~2
    assert (rot6d[0] - rot6d[1]).abs().max() < 0.05  # the rot6d input moves by ~the tilt
    assert rot6d.shape == (2, 9)
    # q and -q give the same features; a zero (padding) quaternion gives the identity's rot6d
    assert torch.allclose(pose_features(-near, "rot6d")[:, 3:], rot6d[:, 3:], atol=1e-6)
    eye = pose_features(torch.zeros(1, 7), "rot6d")[0, 3:]
    assert torch.equal(eye, torch.tensor([1.0, 0, 0, 0, 1, 0]))


def test_rot6d_encoder_width_and_unknown_rotation():
    enc = TaskStateEncoder(out_dim=8, hidden_dim=16, rotation="rot6d")
    state, mask = _state()
    assert enc(state, mask)[0].shape == (4, 3, 8) and enc.mlp.in_features == 9
    with pytest.raises(ValueError, match="rotation must be one of"):
        TaskStateEncoder(out_dim=8, rotation="euler")
