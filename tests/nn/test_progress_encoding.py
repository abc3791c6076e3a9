import pytest
import torch

from motif_rl.nn import ProgressPositionalEncoding, sinusoidal_features


def test_sinusoidal_features_at_zero_and_shape():
    f = sinusoidal_features(torch.zeros(2, 3), 8)
    assert f.shape == (2, 3, 8)
    assert torch.equal(f[..., :4], torch.ones(2, 3, 4))  # cos(0)
    assert torch.equal(f[..., 4:], torch.zeros(2, 3, 4))  # sin(0)
    with pytest.raises(ValueError):
        sinusoidal_features(torch.zeros(3), 7)


def test_encoding_depends_on_progress_and_index():
    pe = ProgressPositionalEncoding(16, max_len=8)
    p = torch.linspace(0, 0.1, 8)[None]
    a, b = pe(p), pe(p + 0.5)
    assert a.shape == (1, 8, 16)
    assert (a - b).abs().amax() > 1e-3  # same steps later in the demo encode differently
    same = pe(torch.full((1, 8), 0.3))
    assert (same[0, 0] - same[0, 1]).abs().amax() > 1e-4  # equal progress, different index
    with pytest.raises(ValueError, match="max_len"):
        pe(torch.zeros(1, 9))
