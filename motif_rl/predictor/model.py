"""The Stage II network: context tokens -> Perceiver resampler R_xi -> z-hat (paper §4.2).

    CONTEXT_TOKENS (B, N_c, D_c), CONTEXT_MASK (B, N_c) --R_xi--> MOTIF_PRED z-hat (B, M, d_e)

M and d_e are those of the frozen Stage I tokenizer, so z-hat lives in z_e's space and
can be quantised with its codebook.
"""

from __future__ import annotations

import torch
from torch import nn

from motif_rl.nn.perceiver import PerceiverResampler


class MotifPredictor(nn.Module):
    """``forward(context (B, N_c, D_c), mask (B, N_c)) -> z_hat (B, M, d_e)``."""

    def __init__(self, cfg, context_dim: int, latent_dim: int):
        super().__init__()
        self.num_tokens, self.latent_dim = cfg.num_latents, latent_dim
        self.resampler = PerceiverResampler(
            context_dim,
            latent_dim,
            dim=cfg.dim,
            depth=cfg.depth,
            heads=cfg.heads,
            dim_head=cfg.dim_head,
            num_latents=cfg.num_latents,
            ff_mult=cfg.ff_mult,
        )

    def forward(self, context: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return self.resampler(context, mask)
