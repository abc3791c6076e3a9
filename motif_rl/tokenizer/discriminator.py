"""Embodiment discriminator D_omega behind a gradient-reversal layer.

Classifies the robot from every motif token: (B, M, d_e) -> logits (B, M, R). The GRL makes
the same backward pass train D_omega to *minimise* its cross-entropy and push the encoder
to *maximise* it (paper: L1 = ... - lambda_adv L_adv).
"""

from __future__ import annotations

import torch
from torch import nn

from motif_rl.config import TokenizerModelConfig
from motif_rl.nn import GradientReversal, make_mlp


class EmbodimentDiscriminator(nn.Module):
    """z (B, M, d_e) -> (B, M, num_embodiments) logits; gradients into ``z`` are reversed."""

    def __init__(
        self,
        latent_dim: int,
        num_embodiments: int,
        hidden_dim: int = 256,
        depth: int = 2,
        grl_scale: float = 1.0,
    ):
        super().__init__()
        self.grl = GradientReversal(grl_scale)
        self.num_classes = num_embodiments
        self.classifier = make_mlp(latent_dim, num_embodiments, hidden_dim, depth)

    @classmethod
    def from_config(cls, cfg: TokenizerModelConfig) -> EmbodimentDiscriminator:
        """``cfg.num_embodiments`` classes (0, i.e. not yet derived from the data: one per
        registered robot)."""
        from motif_rl.embodiment import list_embodiments

        n = cfg.num_embodiments or len(list_embodiments())
        return cls(cfg.latent_dim, n, cfg.discriminator_hidden, cfg.discriminator_depth)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.classifier(self.grl(z))
