"""Perceiver resampler (Flamingo-style): M learned latents cross-attend to a masked context.

One layer (pre-norm; keys/values = context tokens AND the latents themselves, as in
Flamingo's resampler, so a latent always has something to attend to even when the
whole context is masked)::

    context x (B, N_c, D_c) --Linear--> (B, N_c, dim) --LN--.
                                                            +-- concat --> K, V (B, N_c + M, h*dh)
    latents  (B, M, dim) ------------------------------LN---'
                         \\---------------------------------------------> Q    (B, M, h*dh)
    latents = latents + Attn(Q, K, V, mask=[context_mask, True * M])
    latents = latents + FF(latents)

    after ``depth`` layers: LN -> Linear(dim, out_dim) -> z-hat (B, M, out_dim)

Attention is torch's ``scaled_dot_product_attention`` with a boolean mask (True = attend).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class PerceiverAttention(nn.Module):
    """Latents (B, M, dim) attend to [context (B, N, dim), latents]; returns (B, M, dim)."""

    def __init__(self, dim: int, heads: int, dim_head: int):
        super().__init__()
        self.heads, self.dim_head = heads, dim_head
        inner = heads * dim_head
        self.norm_context = nn.LayerNorm(dim)
        self.norm_latents = nn.LayerNorm(dim)
        self.to_q = nn.Linear(dim, inner, bias=False)
        self.to_kv = nn.Linear(dim, 2 * inner, bias=False)
        self.to_out = nn.Linear(inner, dim, bias=False)

    def _split(self, x: torch.Tensor) -> torch.Tensor:  # (B, L, h*dh) -> (B, h, L, dh)
        B, L, _ = x.shape
        return x.view(B, L, self.heads, self.dim_head).transpose(1, 2)

    def forward(
        self, context: torch.Tensor, latents: torch.Tensor, mask: torch.Tensor
    ) -> torch.Tensor:
        x, lat = self.norm_context(context), self.norm_latents(latents)
        q = self._split(self.to_q(lat))  # (B, h, M, dh)
        k, v = self.to_kv(torch.cat([x, lat], dim=1)).chunk(2, dim=-1)  # (B, N + M, h*dh) each
        keep = torch.cat([mask, mask.new_ones(lat.shape[:2])], dim=1)  # (B, N + M) True = attend
        out = F.scaled_dot_product_attention(
            q, self._split(k), self._split(v), attn_mask=keep[:, None, None, :]
        )
        B, _, M, _ = out.shape
        return self.to_out(out.transpose(1, 2).reshape(B, M, self.heads * self.dim_head))


class PerceiverResampler(nn.Module):
    """``forward(context (B, N_c, context_dim), mask (B, N_c) bool) -> (B, num_latents, out_dim)``.

    Paper (Table 7, middle): dim 512, depth 6, 8 heads, dim_head 64, 16 latents.
    ``mask`` True marks real context tokens; masked tokens get no attention weight.
    """

    def __init__(
        self,
        context_dim: int,
        out_dim: int,
        *,
        dim: int = 512,
        depth: int = 6,
        heads: int = 8,
        dim_head: int = 64,
        num_latents: int = 16,
        ff_mult: int = 4,
    ):
        super().__init__()
        if min(context_dim, out_dim, dim, depth, heads, dim_head, num_latents, ff_mult) < 1:
            raise ValueError(
                f"bad perceiver sizes: context_dim={context_dim}, out_dim={out_dim}, dim={dim}, "
                f"depth={depth}, heads={heads}, dim_head={dim_head}, num_latents={num_latents}, "
                f"ff_mult={ff_mult}"
            )
        self.num_latents, self.out_dim = num_latents, out_dim
        self.context_proj = nn.Linear(context_dim, dim) if context_dim != dim else nn.Identity()
        self.latents = nn.Parameter(torch.randn(num_latents, dim) * dim**-0.5)
        self.layers = nn.ModuleList(
            nn.ModuleList(
                [
                    PerceiverAttention(dim, heads, dim_head),
                    nn.Sequential(
                        nn.LayerNorm(dim),
                        nn.Linear(dim, ff_mult * dim),
                        nn.GELU(),
                        nn.Linear(ff_mult * dim, dim),
                    ),
                ]
            )
            for _ in range(depth)
        )
        self.norm = nn.LayerNorm(dim)
        self.to_out = nn.Linear(dim, out_dim)

    def forward(self, context: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        if context.dim() != 3:
            raise ValueError(f"context must be (B, N_c, D_c), got shape {tuple(context.shape)}")
        B, N, _ = context.shape
        if mask is None:
            mask = torch.ones(B, N, dtype=torch.bool, device=context.device)
        elif mask.shape != (B, N):
            raise ValueError(f"context mask has shape {tuple(mask.shape)}, expected {(B, N)}")
        x = self.context_proj(context)  # (B, N_c, dim)
        lat = self.latents.expand(B, -1, -1)  # (B, M, dim)
        for attn, ff in self.layers:
            lat = lat + attn(x, lat, mask.bool())
            lat = lat + ff(lat)
        return self.to_out(self.norm(lat))  # (B, M, out_dim)
