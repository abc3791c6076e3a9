"""Flow-time embedding: tau in [0, 1] -> one of ``num_buckets`` integer buckets -> sinusoid -> MLP.

    tau (B,) --floor(tau * buckets), clamp--> bucket (B,) int64 --sin/cos--> (B, F)
        --Linear-SiLU-Linear--> (B, D)

Discretising tau into buckets (paper Table 7: 1000) is how GR00T N1 feeds flow time to its
DiT; the sinusoid of the bucket index is the usual DiT timestep embedding.
"""

from __future__ import annotations

import math

import torch
from torch import nn


def time_buckets(tau: torch.Tensor, num_buckets: int) -> torch.Tensor:
    """(B,) float tau in [0, 1] -> (B,) int64 bucket in [0, num_buckets - 1]."""
    return (tau * num_buckets).floor().long().clamp_(0, num_buckets - 1)


def bucket_sinusoid(bucket: torch.Tensor, dim: int, max_period: float = 10000.0) -> torch.Tensor:
    """(B,) integer buckets -> (B, dim) [cos, sin] features at geometric frequencies."""
    half = dim // 2
    freqs = torch.exp(
        -math.log(max_period) * torch.arange(half, device=bucket.device, dtype=torch.float32) / half
    )
    args = bucket.float()[:, None] * freqs[None]
    emb = torch.cat([torch.cos(args), torch.sin(args)], dim=-1)
    if dim % 2:
        emb = torch.cat([emb, torch.zeros_like(emb[:, :1])], dim=-1)
    return emb


class FlowTimeEmbedding(nn.Module):
    """``forward(tau (B,)) -> (B, dim)``: bucketised flow time as a conditioning vector."""

    def __init__(self, dim: int, num_buckets: int = 1000, frequency_dim: int = 256):
        super().__init__()
        if num_buckets < 1:
            raise ValueError(f"num_buckets must be >= 1, got {num_buckets}")
        self.num_buckets, self.frequency_dim = num_buckets, frequency_dim
        self.mlp = nn.Sequential(nn.Linear(frequency_dim, dim), nn.SiLU(), nn.Linear(dim, dim))

    def forward(self, tau: torch.Tensor) -> torch.Tensor:
        return self.mlp(bucket_sinusoid(time_buckets(tau, self.num_buckets), self.frequency_dim))
