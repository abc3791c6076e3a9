"""The flow objective on its own: time distribution, interpolation, loss, integrators."""

import math

import numpy as np
import pytest
import torch
from scipy import stats

from motif_rl.policy.flow import FlowMatching, masked_mse


def test_tau_follows_scaled_beta():
    torch.manual_seed(0)
    flow = FlowMatching(alpha=1.5, beta=1.0, noise_scale=0.999)
    tau = flow.sample_tau(20000).numpy().astype(np.float64)
    s = 0.999
    assert tau.min() >= 0.0 and tau.max() <= s
    # tau = s (1 - u), u ~ Beta(1.5, 1): CDF(t) = 1 - (1 - t/s)^1.5
    ks = stats.kstest(tau, lambda t: 1.0 - np.clip(1.0 - t / s, 0.0, 1.0) ** 1.5)
    assert ks.pvalue > 0.01, ks
    assert abs(tau.mean() - 0.4 * s) < 0.01  # E[u] = 1.5 / 2.5 = 0.6
    # and it is NOT the unscaled/unflipped Beta (which is skewed toward the data end)
    assert stats.kstest(tau, stats.beta(1.5, 1.0).cdf).pvalue < 1e-6


def test_interpolation_ends_and_target():
    x0, x1 = torch.randn(2, 4, 3), torch.randn(2, 4, 3)
    torch.testing.assert_close(FlowMatching.interpolate(x0, x1, torch.zeros(2)), x0)  # tau=0: noise
    torch.testing.assert_close(FlowMatching.interpolate(x0, x1, torch.ones(2)), x1)  # tau=1: data
    torch.testing.assert_close(FlowMatching.target_velocity(x0, x1), x1 - x0)


def test_objective_against_hand_computed_value():
    # B=1, H=2, A=2; second chunk step padded, second action dim padded: only entry [0,0,0] counts
    x0 = torch.tensor([[[1.0, 5.0], [7.0, 7.0]]])
    x1 = torch.tensor([[[3.0, -5.0], [0.0, 0.0]]])
    v = torch.tensor([[[1.5, 100.0], [100.0, 100.0]]])
    flow = FlowMatching()
    loss = flow.loss(v, x0, x1, torch.tensor([[True, False]]), torch.tensor([[True, False]]))
    assert math.isclose(float(loss), (1.5 - (3.0 - 1.0)) ** 2)  # 0.25
    # two real entries: mean of (v - (x1 - x0))^2 = ((1.5-2)^2 + (100-(-10))^2) / 2
    loss2 = flow.loss(v, x0, x1, torch.tensor([[True, False]]), torch.tensor([[True, True]]))
    assert math.isclose(float(loss2), (0.25 + 110.0**2) / 2)
    assert (
        float(
            masked_mse(v, v, torch.ones(1, 2, dtype=torch.bool), torch.ones(1, 2, dtype=torch.bool))
        )
        == 0.0
    )


@pytest.mark.parametrize("steps", [1, 4, 7])
def test_euler_recovers_a_linear_flow_exactly(steps):
    """The straight-path flow to a target b has v(x, tau) = (b - x) / (1 - tau): Euler is exact
    on it."""
    g = torch.Generator().manual_seed(1)
    x0, b = torch.randn(3, 16, 8, generator=g), torch.randn(3, 16, 8, generator=g)

    def v(x, tau):
        return (b - x) / (1.0 - tau).reshape(-1, 1, 1)

    out = FlowMatching(steps=steps).integrate(v, x0)
    torch.testing.assert_close(out, b, atol=1e-5, rtol=1e-5)


def test_rk4_is_fourth_order_and_euler_is_not():
    x0 = torch.ones(1, 1, 1)

    def v(x, tau):  # dx/dtau = -x: x(1) = e^-1 x0
        return -x

    exact = math.exp(-1.0)
    rk4 = float(FlowMatching(steps=4, integrator="rk4").integrate(v, x0))
    euler = float(FlowMatching(steps=4).integrate(v, x0))
    assert abs(rk4 - exact) < 1e-4
    assert abs(euler - 0.75**4) < 1e-7  # Euler's (1 - dt)^N
    with pytest.raises(ValueError, match="integrator"):
        FlowMatching(integrator="heun")
