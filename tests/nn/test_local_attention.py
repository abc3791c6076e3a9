import pytest
import torch

from motif_rl.nn import LocalAttentionTransformer, local_attention_mask


def test_mask_is_the_band_of_width_k():
    m = local_attention_mask(6, 1)
    expected = torch.tensor(
        [
            [0, 0, 1, 1, 1, 1],
            [0, 0, 0, 1, 1, 1],
            [1, 0, 0, 0, 1, 1],
            [1, 1, 0, 0, 0, 1],
            [1, 1, 1, 0, 0, 0],
            [1, 1, 1, 1, 0, 0],
        ],
        dtype=torch.bool,
    )
    assert torch.equal(m, expected)
    m8 = local_attention_mask(32, 8)
    i, j = torch.meshgrid(torch.arange(32), torch.arange(32), indexing="ij")
    assert torch.equal(m8, (i - j).abs() > 8)


def test_bad_mask_arguments():
    with pytest.raises(ValueError):
        local_attention_mask(0, 1)
    with pytest.raises(ValueError):
        local_attention_mask(4, -1)


def test_one_layer_only_sees_its_neighbourhood():
    torch.manual_seed(0)
    net = LocalAttentionTransformer(
        d_model=8, num_layers=1, num_heads=2, neighborhood=2, dropout=0.0
    ).eval()
    x = torch.randn(1, 12, 8)
    y = net(x)
    x2 = x.clone()
    x2[0, 9] += torch.randn(8)  # change step 9 (not a constant shift: LayerNorm would hide it)
    y2 = net(x2)
    changed = (y2 - y).abs().amax(-1)[0] > 1e-6
    assert changed[7:12].all()  # |i - 9| <= 2 (and 9 itself)
    assert not changed[:7].any()  # further than k: untouched


def test_heads_must_divide_width():
    with pytest.raises(ValueError, match="divisible"):
        LocalAttentionTransformer(d_model=10, num_layers=1, num_heads=3, neighborhood=1)
