import pytest
import torch

from motif_rl.nn.perceiver import PerceiverResampler


def _resampler(**kw):
    base = dict(dim=16, depth=2, heads=2, dim_head=8, num_latents=5)
    base.update(kw)
    torch.manual_seed(0)
    return PerceiverResampler(12, 7, **base).eval()


@pytest.mark.parametrize("n_context", [1, 3, 40])
def test_output_is_num_latents_by_out_dim_for_any_context_length(n_context):
    out = _resampler()(torch.randn(4, n_context, 12), torch.ones(4, n_context, dtype=torch.bool))
    assert out.shape == (4, 5, 7)


def test_masked_tokens_do_not_change_the_output_and_real_ones_do():
    r = _resampler()
    x = torch.randn(3, 6, 12)
    mask = torch.tensor([[1, 1, 1, 0, 0, 0]] * 3, dtype=torch.bool)
    base = r(x, mask)
    y = x.clone()
    y[:, 3:] = 1000 * torch.randn(3, 3, 12)  # only masked tokens change
    assert torch.allclose(r(y, mask), base, atol=1e-5)
    y[:, 0] += 1.0  # a real token changes
    assert not torch.allclose(r(y, mask), base, atol=1e-3)
    # mask=None means "all real": the masked tokens now matter
    assert not torch.allclose(r(x), base, atol=1e-3)


def test_fully_masked_context_is_finite_and_samples_are_independent():
    r = _resampler()
    x = torch.randn(2, 4, 12)
    mask = torch.tensor([[0, 0, 0, 0], [1, 1, 1, 1]], dtype=torch.bool)
    out = r(x, mask)
    assert torch.isfinite(out).all()
    assert torch.allclose(r(x[1:], mask[1:]), out[1:], atol=1e-5)


def test_gradients_reach_latents_and_context_projection():
    r = _resampler().train()
    x = torch.randn(2, 4, 12, requires_grad=True)
    r(x).pow(2).sum().backward()
    assert r.latents.grad is not None and r.latents.grad.abs().sum() > 0
    assert x.grad.abs().sum() > 0


def test_paper_size_parameter_count_and_identity_projection():
    r = PerceiverResampler(512, 256, dim=512, depth=6, heads=8, dim_head=64, num_latents=16)
    assert isinstance(r.context_proj, torch.nn.Identity)
    assert r.latents.shape == (16, 512) and len(r.layers) == 6
    # per layer: q (512x512) + kv (512x1024) + out (512x512) + FF 2x(512x2048)
    n = sum(p.numel() for p in r.parameters())
    assert (
        6 * (4 * 512 * 512 + 2 * 512 * 2048)
        < n
        < 6 * (4 * 512 * 512 + 2 * 512 * 2048) * 1.02 + 512 * 256 + 16 * 512 + 1000
    )


def test_bad_shapes_are_rejected():
    r = _resampler()
    with pytest.raises(ValueError, match="context must be"):
        r(torch.randn(4, 12))
    with pytest.raises(ValueError, match="mask"):
        r(torch.randn(2, 3, 12), torch.ones(2, 4, dtype=torch.bool))
    with pytest.raises(ValueError, match="bad perceiver sizes"):
        PerceiverResampler(12, 7, depth=0)
