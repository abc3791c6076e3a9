"""The flow-matching objective and its ODE integrators, independent of any network (paper §3.2).

Convention (the paper's, and GR00T N1's):

    tau = 0  ->  x_0 ~ N(0, I)          NOISE
    tau = 1  ->  x_1 = a_{t:t+H_a}      DATA (the normalised action chunk)

    x_tau = (1 - tau) x_0 + tau x_1          straight path
    target velocity  u = dx_tau/dtau = x_1 - x_0
    L_3 = E || v_theta(x_tau, tau | ...) - (x_1 - x_0) ||^2
                                             (mean over real chunk steps and action dims)

Training time: tau = s * (1 - u), u ~ Beta(alpha=1.5, beta=1.0), s = 0.999, so tau lies in
[0, s] with density 1.5/s * (1 - tau/s)^0.5 - most mass near the noise end, never pure
data (GR00T's ``sample_time`` writes (s - u)/s, which can dip just below 0; this form
stays in [0, s]). Inference integrates dx/dtau = v from tau=0 to 1 in ``steps`` Euler
steps (paper: 4) or classic RK4 steps. (Algorithm 1 of the paper writes
"tau ~ U(0,1), x_1 ~ N(0, I)", which contradicts its own §3.2 and Table 7; §3.2 + Table 7
are followed here.)
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from motif_rl.nn.time_embedding import time_buckets

VelocityFn = Callable[
    [torch.Tensor, torch.Tensor], torch.Tensor
]  # (x_tau (B, ...), tau (B,)) -> v (B, ...)


def masked_mse(
    pred: torch.Tensor, target: torch.Tensor, step_mask: torch.Tensor, dim_mask: torch.Tensor
) -> torch.Tensor:
    """Mean of (pred - target)^2 over real entries: pred/target (B, H, A), step_mask (B, H),
    dim_mask (B, A)."""
    w = (step_mask.bool()[:, :, None] & dim_mask.bool()[:, None, :]).to(pred.dtype)
    return ((pred - target).pow(2) * w).sum() / w.sum().clamp_min(1.0)


class FlowMatching(nn.Module):
    """Time sampling, interpolation, target, masked loss and integration of a velocity field."""

    def __init__(
        self,
        alpha: float = 1.5,
        beta: float = 1.0,
        noise_scale: float = 0.999,
        num_buckets: int = 1000,
        steps: int = 4,
        integrator: str = "euler",
    ):
        super().__init__()
        if integrator not in ("euler", "rk4"):
            raise ValueError(f"integrator must be 'euler' or 'rk4', got {integrator!r}")
        if steps < 1:
            raise ValueError(f"integration steps must be >= 1, got {steps}")
        self.alpha, self.beta, self.noise_scale = float(alpha), float(beta), float(noise_scale)
        self.num_buckets, self.steps, self.integrator = num_buckets, steps, integrator

    @classmethod
    def from_config(cls, cfg) -> FlowMatching:  # cfg: motif_rl.config.policy.FlowConfig
        return cls(
            cfg.beta_alpha,
            cfg.beta_beta,
            cfg.noise_scale,
            cfg.num_buckets,
            cfg.inference_steps,
            cfg.integrator,
        )

    # -- training --------------------------------------------------------------------------------
    def sample_tau(self, batch_size: int, device=None) -> torch.Tensor:
        """(B,) flow times tau = s * (1 - u), u ~ Beta(alpha, beta) (torch's global RNG)."""
        dist = torch.distributions.Beta(torch.tensor(self.alpha), torch.tensor(self.beta))
        u = dist.sample((batch_size,))
        return (self.noise_scale * (1.0 - u)).to(device)

    def buckets(self, tau: torch.Tensor) -> torch.Tensor:
        """(B,) tau -> (B,) int64 time bucket used by the time embedding."""
        return time_buckets(tau, self.num_buckets)

    @staticmethod
    def interpolate(x0: torch.Tensor, x1: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
        """x_tau = (1 - tau) x0 + tau x1; x0 = noise, x1 = data, tau (B,)."""
        t = tau.reshape(-1, *([1] * (x0.ndim - 1))).to(x0.dtype)
        return (1 - t) * x0 + t * x1

    @staticmethod
    def target_velocity(x0: torch.Tensor, x1: torch.Tensor) -> torch.Tensor:
        """u = x1 - x0 (data minus noise)."""
        return x1 - x0

    def loss(
        self,
        velocity: torch.Tensor,
        x0: torch.Tensor,
        x1: torch.Tensor,
        step_mask: torch.Tensor,
        dim_mask: torch.Tensor,
    ) -> torch.Tensor:
        """L_3: masked MSE between predicted velocity (B, H, A) and x1 - x0."""
        return masked_mse(velocity, self.target_velocity(x0, x1), step_mask, dim_mask)

    # -- inference -------------------------------------------------------------------------------
    def integrate(
        self,
        velocity_fn: VelocityFn,
        x0: torch.Tensor,
        steps: int | None = None,
        integrator: str | None = None,
    ) -> torch.Tensor:
        """x_1 = x_0 + int_0^1 v(x_tau, tau) dtau with ``steps`` uniform steps (Euler or RK4)."""
        steps = steps or self.steps
        integrator = integrator or self.integrator
        dt = 1.0 / steps
        x = x0
        B = x0.shape[0]
        for k in range(steps):
            t = torch.full((B,), k * dt, device=x0.device, dtype=x0.dtype)
            if integrator == "euler":
                x = x + dt * velocity_fn(x, t)
            else:
                k1 = velocity_fn(x, t)
                k2 = velocity_fn(x + 0.5 * dt * k1, t + 0.5 * dt)
                k3 = velocity_fn(x + 0.5 * dt * k2, t + 0.5 * dt)
                k4 = velocity_fn(x + dt * k3, t + dt)
                x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x
