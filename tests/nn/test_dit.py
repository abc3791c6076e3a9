"""DiT trunk: adaLN-Zero identity at init, time conditioning, context masking, cached context."""

import torch

from motif_rl.nn.dit import DiT
from motif_rl.nn.time_embedding import FlowTimeEmbedding, time_buckets


def _inputs(B=3, N=5, Nc=4, D=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (
        torch.randn(B, N, D, generator=g),
        torch.randn(B, D, generator=g),
        torch.randn(B, Nc, D, generator=g),
    )


def _randomise_ada(dit):
    with torch.no_grad():
        for m in [b.ada[1] for b in dit.blocks] + [dit.ada_out[1]]:
            m.weight.normal_(0, 0.2)
            m.bias.normal_(0, 0.2)


def test_zero_init_blocks_are_identity_before_final_norm():
    dit = DiT(16, depth=2, num_heads=4).eval()
    x, cond, ctx = _inputs()
    h = x
    for blk, kv in zip(dit.blocks, dit.context_cache(ctx)):
        h = blk(h, cond, kv, None, None)
    torch.testing.assert_close(h, x)  # adaLN-Zero gates start at 0


def test_output_depends_on_time_condition_and_context():
    torch.manual_seed(0)
    dit = DiT(16, depth=2, num_heads=4).eval()
    _randomise_ada(dit)
    x, cond, ctx = _inputs()
    y = dit(x, cond, ctx)
    assert y.shape == x.shape
    assert not torch.allclose(y, dit(x, cond + 1.0, ctx))
    assert not torch.allclose(y, dit(x, cond, ctx + 1.0))


def test_context_mask_hides_padding_and_cache_matches():
    torch.manual_seed(0)
    dit = DiT(16, depth=2, num_heads=4).eval()
    _randomise_ada(dit)
    x, cond, ctx = _inputs(Nc=4)
    mask = torch.tensor([[True, True, False, False]] * 3)
    y = dit(x, cond, ctx, mask)
    ctx2 = ctx.clone()
    ctx2[:, 2:] = 100.0  # padded tokens change: output must not
    torch.testing.assert_close(dit(x, cond, ctx2, mask), y)
    torch.testing.assert_close(dit(x, cond, ctx[:, :2]), y, atol=1e-5, rtol=1e-5)  # = dropping them
    torch.testing.assert_close(dit(x, cond, dit.context_cache(ctx), mask), y)


def test_all_padding_context_is_finite():
    dit = DiT(16, depth=1, num_heads=4).eval()
    _randomise_ada(dit)
    x, cond, ctx = _inputs()
    y = dit(x, cond, ctx, torch.zeros(3, 4, dtype=torch.bool))
    assert torch.isfinite(y).all()


def test_time_buckets_cover_1000_bins():
    tau = torch.tensor([0.0, 0.0004, 0.001, 0.4999, 0.999, 1.0])
    assert time_buckets(tau, 1000).tolist() == [0, 0, 1, 499, 999, 999]
    emb = FlowTimeEmbedding(8, 1000, frequency_dim=16)
    out = emb(tau)
    assert out.shape == (6, 8)
    torch.testing.assert_close(out[0], out[1])  # same bucket, same embedding
    assert not torch.allclose(out[1], out[2])
