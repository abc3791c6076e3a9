import pytest
import torch

from motif_rl.nn import GradientReversal, grad_reverse


def test_forward_is_identity_and_backward_flips_sign():
    x = torch.tensor([1.0, -2.0, 3.0], requires_grad=True)
    y = grad_reverse(x, scale=1.0)
    assert torch.equal(y, x)
    (y * torch.tensor([1.0, 2.0, 3.0])).sum().backward()
    assert torch.equal(x.grad, torch.tensor([-1.0, -2.0, -3.0]))


def test_scale_multiplies_the_reversed_gradient():
    x = torch.ones(2, requires_grad=True)
    GradientReversal(0.5)(x).pow(2).sum().backward()  # d/dx x^2 = 2 -> -0.5 * 2
    assert torch.allclose(x.grad, torch.full((2,), -1.0))


def test_negative_scale_rejected():
    with pytest.raises(ValueError):
        GradientReversal(-1.0)
