"""Progress-aware positional encoding: sinusoidal features of the normalised time p = t/T.

A window's steps carry their demonstration progress ``p in [0, 1]`` (not just their index
in the window), so the same motion at the start or the end of a task encodes differently.
A learned per-index embedding is added as well: within one window, p changes by only
~H_s/T, which on long demonstrations is too small to order the steps reliably.
"""

from __future__ import annotations

import math

import torch
from torch import nn


def sinusoidal_features(
    p: torch.Tensor, dim: int, scale: float = 1000.0, max_period: float = 10000.0
) -> torch.Tensor:
    """``p`` (...,) -> (..., dim): [cos(scale p w_k), sin(scale p w_k)], w_k geometric in
    [1/max_period, 1].

    The same form as Transformer / DiT timestep embeddings with ``t = scale * p``.
    """
    if dim % 2:
        raise ValueError(f"sinusoidal feature dim must be even, got {dim}")
    half = dim // 2
    freqs = torch.exp(
        -math.log(max_period) * torch.arange(half, dtype=torch.float32, device=p.device) / half
    )
    angles = (scale * p.float()).unsqueeze(-1) * freqs  # (..., half)
    return torch.cat([torch.cos(angles), torch.sin(angles)], dim=-1)


class ProgressPositionalEncoding(nn.Module):
    """(B, T) progress -> (B, T, d_model) encoding to add to the step features.

    ``Linear(sinusoidal(p))`` + a learned embedding of the step index ``0..max_len-1``.
    """

    def __init__(
        self, d_model: int, max_len: int, num_frequencies: int = 64, scale: float = 1000.0
    ):
        super().__init__()
        self.num_frequencies = num_frequencies
        self.scale = scale
        self.progress_proj = nn.Linear(2 * num_frequencies, d_model)
        self.index_embedding = nn.Embedding(max_len, d_model)

    def forward(self, progress: torch.Tensor) -> torch.Tensor:
        if progress.dim() != 2:
            raise ValueError(f"progress must be (B, T), got shape {tuple(progress.shape)}")
        T = progress.shape[1]
        if T > self.index_embedding.num_embeddings:
            raise ValueError(
                f"window of {T} steps is longer than this encoding's max_len "
                f"{self.index_embedding.num_embeddings}"
            )
        feats = sinusoidal_features(progress, 2 * self.num_frequencies, scale=self.scale)
        index = torch.arange(T, device=progress.device)
        return self.progress_proj(feats) + self.index_embedding(index)  # (B, T, d_model)
