"""Local-attention Transformer: every step attends only to steps within ``k`` of it.

Mask for T=6, k=1 (``.`` = may attend, ``x`` = blocked)::

    . . x x x x
    . . . x x x
    x . . . x x
    x x . . . x
    x x x . . .
    x x x x . .

Built from torch's own ``nn.TransformerEncoder`` (pre-norm) with a banded boolean mask.
"""

from __future__ import annotations

import torch
from torch import nn


def local_attention_mask(length: int, neighborhood: int, device=None) -> torch.Tensor:
    """(length, length) bool mask, ``True`` where attention is BLOCKED (``|i - j| > neighborhood``).

    This is the convention of ``nn.MultiheadAttention``'s boolean ``attn_mask``.
    """
    if length < 1 or neighborhood < 0:
        raise ValueError(f"need length >= 1 and neighborhood >= 0, got {length}, {neighborhood}")
    idx = torch.arange(length, device=device)
    return (idx[:, None] - idx[None, :]).abs() > neighborhood


class LocalAttentionTransformer(nn.Module):
    """(B, T, d_model) -> (B, T, d_model): ``num_layers`` pre-norm Transformer layers, banded
    attention."""

    def __init__(
        self,
        d_model: int,
        num_layers: int,
        num_heads: int,
        neighborhood: int,
        dropout: float = 0.1,
        ff_mult: int = 4,
    ):
        super().__init__()
        if d_model % num_heads:
            raise ValueError(f"d_model={d_model} is not divisible by num_heads={num_heads}")
        self.neighborhood = neighborhood
        layer = nn.TransformerEncoderLayer(
            d_model,
            num_heads,
            dim_feedforward=ff_mult * d_model,
            dropout=dropout,
            activation="gelu",
            batch_first=True,
            norm_first=True,
        )
        # enable_nested_tensor only matters with padding masks; off avoids a torch warning.
        self.layers = nn.TransformerEncoder(
            layer, num_layers, norm=nn.LayerNorm(d_model), enable_nested_tensor=False
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mask = local_attention_mask(x.shape[1], self.neighborhood, device=x.device)
        return self.layers(x, mask=mask)
