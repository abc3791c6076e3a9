"""The gt-motif oracle with tokenizer.model.gripper_channel: the expert's gripper commands
become the windows' 10th value, laid out like the training windows, and feed the tokenizer."""

import pytest
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.canonical import gripper_state
from motif_rl.embodiment import get_embodiment, robot_index
from motif_rl.envs.spec import list_tasks
from motif_rl.policy.oracle import OracleReferenceWindow, ReferenceTrajectory
from motif_rl.tokenizer.model import MotifTokenizer
from motif_rl.tokenizer.modules import make_codebook_module, make_encoder_module
from tests.tokenizer.conftest import tiny_model_config

SPEC = get_embodiment("xarm6")  # gripper commands 0 (open) .. 0.81 (closed): not already +-1


def _trajectory(T: int, with_actions: bool = True) -> ReferenceTrajectory:
    g = torch.Generator().manual_seed(T)
    pos = torch.cumsum(torch.rand(T + 1, 3, generator=g) * 0.01, 0)
    quat = torch.nn.functional.normalize(
        torch.tensor([1.0, 0.0, 0.0, 0.0]) + 0.05 * torch.randn(T + 1, 4, generator=g), dim=-1
    )
    actions = torch.randn(T, SPEC.action_dim, generator=g)
    actions[:, -1] = torch.where(torch.arange(T) < T // 2, SPEC.gripper_open, SPEC.gripper_closed)
    return ReferenceTrajectory.from_poses(
        torch.cat([pos, quat], -1), success=True, actions=actions if with_actions else None
    )


def _step(module, seed: int, init: bool) -> TensorDict:
    td = TensorDict(
        {
            keys.EPISODE_SEED: torch.tensor([seed]),
            keys.TASK_ID: torch.tensor([list_tasks().index("PushCube")]),
            keys.ROBOT_ID: torch.tensor([robot_index("xarm6")]),
            keys.IS_INIT: torch.tensor([[init]]),
        },
        batch_size=[1],
    )
    return module(td)


def test_reference_actions_follow_the_window_rows():
    ref = _trajectory(T=10)
    assert ref.actions.shape == (11, SPEC.action_dim)
    assert torch.equal(ref.actions[10], ref.actions[9])  # the final row repeats a_{T-1}
    assert torch.equal(ref.window_actions(8, 4), ref.actions[[8, 9, 10, 10]])
    assert torch.equal(ref.window_actions(25, 4), ref.actions[[9, 10, 10, 10]])


def test_oracle_windows_carry_the_gripper_and_feed_a_gripper_tokenizer():
    ref = _trajectory(T=40)
    plain = OracleReferenceWindow("xarm6", window=32, ktc=True, reference=lambda t, s: ref)
    grip = OracleReferenceWindow(
        "xarm6", window=32, ktc=True, reference=lambda t, s: ref, gripper_channel=True
    )
    tokenizer = MotifTokenizer(tiny_model_config(gripper_channel=True), 32).eval()
    encode, lookup = make_encoder_module(tokenizer), make_codebook_module(tokenizer)
    for t in range(12):
        a, b = _step(plain, 1, t == 0), _step(grip, 1, t == 0)
        window = b[keys.POSE_WINDOW]
        assert window.shape == (1, 32, 10)
        assert torch.equal(window[..., :9], a[keys.POSE_WINDOW])
        expect = gripper_state(
            ref.window_actions(t, 32)[:, -1], SPEC.gripper_open, SPEC.gripper_closed
        )
        assert torch.allclose(window[0, :, 9], expect)
    assert set(window[0, :, 9].tolist()) == {-1.0, 1.0}  # the expert closes mid-window
    out = lookup(encode(b))
    assert out[keys.MOTIF_Z_Q].shape == (1, tokenizer.num_tokens, 8)
    with pytest.raises(ValueError, match="gripper_channel=true"):  # a 9-D window: named
        encode(a)


def test_reference_without_actions_is_refused_with_the_channel():
    ref = _trajectory(T=40, with_actions=False)
    grip = OracleReferenceWindow(
        "xarm6", window=32, ktc=True, reference=lambda t, s: ref, gripper_channel=True
    )
    with pytest.raises(ValueError, match="no actions"):
        _step(grip, 1, True)
