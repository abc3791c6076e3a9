"""Nearest-neighbour vector quantiser with a straight-through gradient (van den Oord et al., 2017).

Codebook collapse guard: **data-dependent init + dead-code re-initialisation.** On the
first training forward the codebook is filled with randomly chosen encoder outputs of
that batch (a cheap stand-in for k-means init), and every ``reinit_every`` training
forwards each code whose running usage (an EMA of its share of the assignments) has fallen
below ``dead_threshold / K`` is moved onto a random encoder output of the current batch.
Both use torch's global RNG, so seeded runs repeat and resume exactly.
"""

from __future__ import annotations

import torch
from torch import nn


def codebook_perplexity(codes: torch.Tensor, num_codes: int) -> torch.Tensor:
    """exp(entropy) of the code histogram of ``codes`` (any shape, int): 1 = one code,
    K = uniform."""
    counts = torch.bincount(codes.reshape(-1), minlength=num_codes).float()
    probs = counts / counts.sum().clamp_min(1.0)
    entropy = -(probs * torch.log(probs.clamp_min(1e-12))).sum()
    return torch.exp(entropy)


class VectorQuantizer(nn.Module):
    """(..., D) continuous vectors -> nearest of K codebook vectors.

    ``forward(z_e)`` returns ``(z_q, z_q_st, codes)``:
      - ``z_q`` (..., D): the chosen codebook vectors, gradient flows to the codebook
        (use it for the codebook / commitment losses);
      - ``z_q_st`` (..., D): same values, straight-through gradient to ``z_e`` (feed the decoder);
      - ``codes`` (...,) int64: indices of the chosen codes.
    """

    def __init__(
        self,
        num_codes: int,
        dim: int,
        dead_threshold: float = 0.03,
        usage_decay: float = 0.99,
        reinit_every: int = 50,
        data_init: bool = True,
    ):
        super().__init__()
        if num_codes < 2 or dim < 1:
            raise ValueError(f"need num_codes >= 2 and dim >= 1, got {num_codes}, {dim}")
        self.num_codes = num_codes
        self.dim = dim
        self.dead_threshold = dead_threshold
        self.usage_decay = usage_decay
        self.reinit_every = reinit_every
        self.data_init = data_init
        self.codebook = nn.Embedding(num_codes, dim)
        nn.init.uniform_(self.codebook.weight, -1.0 / num_codes, 1.0 / num_codes)
        # Running share of assignments per code (sums to ~1), a forward counter, an init flag.
        self.register_buffer("usage", torch.full((num_codes,), 1.0 / num_codes))
        self.register_buffer("num_updates", torch.zeros((), dtype=torch.long))
        self.register_buffer("initialized", torch.tensor(not data_init))

    def dead_codes(self) -> torch.Tensor:
        """(K,) bool: codes whose running usage is below ``dead_threshold / K``."""
        return self.usage < self.dead_threshold / self.num_codes

    def nearest_codes(self, z: torch.Tensor) -> torch.Tensor:
        """(N, D) -> (N,) index of the nearest code in Euclidean distance."""
        w = self.codebook.weight
        dist = z.pow(2).sum(-1, keepdim=True) - 2 * z @ w.t() + w.pow(2).sum(-1)[None, :]
        return dist.argmin(dim=-1)

    @torch.no_grad()
    def _maintain(self, flat: torch.Tensor) -> None:
        """Training-time codebook upkeep: data init once, then dead-code re-initialisation."""
        if not bool(self.initialized):
            pick = torch.randint(flat.shape[0], (self.num_codes,), device=flat.device)
            self.codebook.weight.copy_(flat[pick])
            self.initialized.fill_(True)
            return
        if self.reinit_every > 0 and int(self.num_updates) % self.reinit_every == 0:
            dead = self.dead_codes()
            n_dead = int(dead.sum())
            if n_dead:
                pick = torch.randint(flat.shape[0], (n_dead,), device=flat.device)
                self.codebook.weight[dead] = flat[pick]
                self.usage[dead] = 1.0 / self.num_codes  # give re-seeded codes a fresh start

    def forward(self, z_e: torch.Tensor):
        if z_e.shape[-1] != self.dim:
            raise ValueError(
                f"VectorQuantizer expects last dim {self.dim}, got shape {tuple(z_e.shape)}"
            )
        flat = z_e.reshape(-1, self.dim)
        if self.training:
            self._maintain(flat.detach())
        codes = self.nearest_codes(flat.detach())
        if self.training:
            with torch.no_grad():
                share = torch.bincount(codes, minlength=self.num_codes).float() / codes.numel()
                self.usage.mul_(self.usage_decay).add_(share, alpha=1 - self.usage_decay)
                self.num_updates.add_(1)
        z_q = self.codebook(codes).view_as(z_e)
        z_q_st = z_e + (z_q - z_e).detach()
        return z_q, z_q_st, codes.view(z_e.shape[:-1])

    def lookup(self, codes: torch.Tensor) -> torch.Tensor:
        """(...,) int64 code indices -> (..., D) codebook vectors."""
        return self.codebook(codes)

    def quantize(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Inference-time quantisation (no upkeep): (..., D) -> (z_q (..., D), codes (...,))."""
        codes = self.nearest_codes(z.reshape(-1, self.dim)).view(z.shape[:-1])
        return self.codebook(codes), codes
