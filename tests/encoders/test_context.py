import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.config.predictor import EncoderConfig
from motif_rl.encoders import build_context_encoder, make_context_module

sys.path.insert(0, str(Path(__file__).parent))
from conftest import tiny_dinov2  # noqa: E402


def _batch(B=3, rgb=True):
    g = torch.Generator().manual_seed(0)
    d = {
        keys.TASK_STATE: torch.randn(B, 3, 7, generator=g),
        keys.TASK_STATE_MASK: torch.tensor([[True, True, False]] * B),
        keys.INSTRUCTION_ID: torch.tensor([0, 4, 5])[:B],
    }
    if rgb:
        d[keys.RGB_BASE] = torch.randint(0, 256, (B, 16, 16, 3), generator=g, dtype=torch.uint8)
        d[keys.RGB_WRIST] = torch.randint(0, 256, (B, 16, 16, 3), generator=g, dtype=torch.uint8)
    return TensorDict(d, [B])


def test_state_vision_language_tokens_are_concatenated_with_their_masks():
    cfg = EncoderConfig(
        state=True,
        vision="cnn",
        image_size=16,
        cnn_channels=4,
        language="fixed",
        fixed_dim=8,
        context_dim=10,
    )
    ctx = build_context_encoder(cfg)
    out = make_context_module(ctx)(_batch())
    tokens, mask = out[keys.CONTEXT_TOKENS], out[keys.CONTEXT_MASK]
    assert tokens.shape == (
        3,
        3 + 2 * 4 + 1,
        10,
    )  # 3 entities + 2 cameras x 4 patches + 1 instruction token
    assert mask[:, 2].logical_not().all() and mask[:, 3:].all()
    assert list(ctx.parts) == ["state", "vision", "language"]
    ident = ctx.identity()
    assert (
        ident["parts"]["language"]["kind"] == "fixed" and ident["parts"]["vision"]["kind"] == "cnn"
    )


def test_missing_images_name_the_fix():
    ctx = build_context_encoder(
        EncoderConfig(state=False, vision="cnn", image_size=16, language="none", context_dim=8)
    )
    with pytest.raises(KeyError, match="vision=none") as info:
        make_context_module(ctx)(_batch(rgb=False))
    msg = str(info.value)
    assert "motif-rl demos render DATASET --out DATASET-rgb" in msg  # training: what to run
    assert "add --obs rgb" in msg  # evaluating


def test_checkpoint_state_leaves_out_frozen_backbones_and_round_trips():
    cfg = EncoderConfig(
        state=True, vision="dinov2", image_size=28, language="fixed", fixed_dim=8, context_dim=8
    )
    ctx = build_context_encoder(cfg, vision_model=tiny_dinov2())
    state = ctx.checkpoint_state()
    assert not any(".backbone." in f".{k}" for k in state) and "parts.language.table" in state
    assert any("backbone" in k for k in ctx.state_dict())
    other = build_context_encoder(cfg, vision_model=tiny_dinov2())
    other.load_checkpoint_state(state, "test")
    b = _batch()
    torch.testing.assert_close(
        make_context_module(other)(b.clone())[keys.CONTEXT_TOKENS],
        make_context_module(ctx)(b.clone())[keys.CONTEXT_TOKENS],
    )
    assert ctx.identity()["frozen"] == ["vision", "language"]


def test_config_rejects_no_observation_and_unknown_options():
    with pytest.raises(ValueError, match="needs an observation"):
        EncoderConfig(state=False, vision="none")
    with pytest.raises(ValueError, match="vision must be one of"):
        EncoderConfig(vision="resnet")
