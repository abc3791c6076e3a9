"""The 1-D temporal conditional U-Net: shapes, FiLM conditioning, the horizon constraint."""

import pytest
import torch

from motif_rl.baselines.unet1d import ConditionalUnet1D, SinusoidalPosEmb


def tiny(**kw) -> ConditionalUnet1D:
    torch.manual_seed(0)
    base = dict(
        input_dim=5,
        global_cond_dim=7,
        diffusion_step_embed_dim=16,
        down_dims=[16, 32, 64],
        n_groups=8,
    )
    return ConditionalUnet1D(**{**base, **kw})


@pytest.mark.parametrize("T", [16, 8, 4])
def test_output_has_the_input_shape_and_every_level_is_used(T):
    net = tiny()
    x, cond = torch.randn(3, T, 5), torch.randn(3, 7)
    out = net(x, torch.tensor([0, 50, 99]), cond)
    assert out.shape == (3, T, 5) and torch.isfinite(out).all()
    out.sum().backward()
    no_grad = [n for n, p in net.named_parameters() if p.grad is None]
    assert not no_grad, no_grad  # down, mid, up and final blocks all take part


def test_an_int_timestep_broadcasts_to_the_batch():
    net = tiny()
    x, cond = torch.randn(2, 16, 5), torch.randn(2, 7)
    torch.testing.assert_close(net(x, 10, cond), net(x, torch.tensor([10, 10]), cond))


@pytest.mark.parametrize("scale", [True, False])
def test_film_conditioning_changes_the_output_per_sample(scale):
    net = tiny(cond_predict_scale=scale)
    x = torch.randn(1, 16, 5).expand(2, -1, -1)
    cond = torch.randn(2, 7)
    out = net(x, torch.tensor([5, 5]), cond)
    assert (out[0] - out[1]).abs().max() > 1e-3  # same noisy chunk, other condition
    same = net(x, torch.tensor([5, 5]), cond[:1].expand(2, -1))
    torch.testing.assert_close(same[0], same[1])
    # the diffusion step is part of the FiLM input too
    assert (net(x, torch.tensor([5, 80]), cond[:1].expand(2, -1))[0] - same[1]).abs().max() > 0


def test_each_residual_block_modulates_by_its_condition():
    net = tiny()
    block = net.mid_modules[0]
    h = torch.randn(2, 64, 4)
    c = torch.randn(2, block.cond_encoder[1].in_features)
    with torch.no_grad():
        block.cond_encoder[1].weight.zero_()
        block.cond_encoder[1].bias.zero_()
    zero = block(h, c)  # scale 0, bias 0: only the residual path is left
    torch.testing.assert_close(zero, block.residual_conv(h) + block.blocks[1](torch.zeros_like(h)))


def test_a_horizon_the_levels_cannot_halve_is_refused():
    with pytest.raises(ValueError, match="divisible by 4"):
        tiny()(torch.randn(1, 10, 5), 0, torch.randn(1, 7))


def test_sinusoidal_embedding_matches_the_reference_formula():
    emb = SinusoidalPosEmb(8)(torch.tensor([0.0, 3.0]))
    freq = torch.exp(torch.arange(4) * -(torch.log(torch.tensor(10000.0)) / 3))
    torch.testing.assert_close(emb[1], torch.cat([(3 * freq).sin(), (3 * freq).cos()]))
    torch.testing.assert_close(emb[0], torch.tensor([0.0] * 4 + [1.0] * 4))
