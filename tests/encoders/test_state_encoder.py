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
