import pytest
import torch

from motif_rl import keys
from motif_rl.config.tokenizer import conv_output_length
from motif_rl.tokenizer.model import MotifTokenizer
from motif_rl.tokenizer.modules import (
    make_codebook_module,
    make_encoder_module,
    make_tokenizer_module,
)

from .conftest import tiny_model_config


def test_conv_output_length_paper_stack():
    assert conv_output_length(32, [5, 3], [2, 1]) == 16  # H_s=32 -> M=16 (paper Table 7)
    assert conv_output_length(32, [5, 3], [2, 2]) == 8
    assert conv_output_length(31, [5, 3], [2, 1]) == 16


@pytest.mark.parametrize(
    "H,strides,M", [(32, [2, 1], 16), (32, [2, 2], 8), (16, [1, 1], 16), (31, [2, 1], 16)]
)
def test_shapes_through_the_model(H, strides, M):
    cfg = tiny_model_config(conv_strides=strides, num_tokens=M)
    model = MotifTokenizer(cfg, H).eval()
    B = 3
    z_e, z_q, codes, recon = model(
        torch.randn(B, H, 9), torch.rand(B, H), torch.ones(B, H, dtype=torch.bool)
    )
    assert z_e.shape == (B, M, cfg.latent_dim) and z_q.shape == z_e.shape
    assert codes.shape == (B, M) and codes.dtype == torch.int64
    assert recon.shape == (B, H, 9)


def test_straight_through_gradients_reach_the_encoder(tiny_cfg):
    model = MotifTokenizer(tiny_cfg, 32)
    x = torch.randn(4, 32, 9)
    _, _, _, recon = model(x, torch.rand(4, 32))
    (recon - x).pow(2).mean().backward()  # reconstruction only: reaches the encoder through ST
    enc_grads = [p.grad for p in model.encoder.parameters() if p.requires_grad]
    assert all(g is not None for g in enc_grads[:4])
    assert model.encoder.input_proj.weight.grad.abs().sum() > 0
    assert (
        model.quantizer.codebook.weight.grad is None
    )  # the codebook learns from its own term only


def test_padded_steps_do_not_change_the_tokens(tiny_cfg):
    model = MotifTokenizer(tiny_cfg, 32).eval()
    x, p = torch.randn(1, 32, 9), torch.rand(1, 32)
    mask = torch.ones(1, 32, dtype=torch.bool)
    mask[0, 24:] = False
    x2 = x.clone()
    x2[0, 24:] = 100.0
    assert torch.allclose(model.encode(x, p, mask), model.encode(x2, p, mask))


def test_bad_window_shapes_name_the_fix(tiny_cfg):
    model = MotifTokenizer(tiny_cfg, 32)
    with pytest.raises(ValueError, match=r"expects \(B, 32, 9\).*data.window_size=32"):
        model(torch.randn(2, 31, 9), torch.rand(2, 31))
    with pytest.raises(ValueError, match=r"expects \(B, 32, 9\)"):
        model(torch.randn(2, 32, 7), torch.rand(2, 32))
    with pytest.raises(ValueError, match="window_progress"):
        model(torch.randn(2, 32, 9), torch.rand(2, 16))
    with pytest.raises(ValueError, match="window_mask"):
        model(torch.randn(2, 32, 9), torch.rand(2, 32), torch.ones(2, 5, dtype=torch.bool))


def test_num_tokens_must_match_the_conv_stack():
    with pytest.raises(ValueError, match="num_tokens"):
        MotifTokenizer(tiny_model_config(num_tokens=12), 32)


def test_normalization_round_trip(tiny_cfg):
    model = MotifTokenizer(tiny_cfg, 32)
    model.set_normalization(torch.arange(9.0), torch.full((9,), 2.0))
    x = torch.randn(2, 32, 9)
    assert torch.allclose(model.denormalize(model.normalize(x)), x, atol=1e-6)
    assert torch.allclose(model.normalize(x), (x - torch.arange(9.0)) / 2)


def test_tensordict_modules(tiny_cfg, batch):
    model = MotifTokenizer(tiny_cfg, 32).eval()
    td = make_tokenizer_module(model)(batch.copy())
    assert td[keys.MOTIF_Z_E].shape == (6, 16, tiny_cfg.latent_dim)
    assert td[keys.MOTIF_CODES].shape == (6, 16)
    assert td[keys.POSE_WINDOW_RECON].shape == (6, 32, 9)
    enc = make_encoder_module(model)(batch.copy())
    assert torch.allclose(enc[keys.MOTIF_Z_E], td[keys.MOTIF_Z_E])
    q = make_codebook_module(model)(enc)
    assert torch.equal(q[keys.MOTIF_CODES], td[keys.MOTIF_CODES])
    assert torch.allclose(q[keys.MOTIF_Z_Q], td[keys.MOTIF_Z_Q])
