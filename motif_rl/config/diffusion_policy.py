"""The ``baseline_dp:`` section: the Diffusion Policy baseline (``run.method=diffusion-policy``).

Read by ``config.loader`` next to ``RecipeConfig`` (it is not a ``RecipeConfig`` field, so the
run and stage hashes of MOTIF recipes do not depend on it); the cpu preset sets it in
``recipes/presets/cpu.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from motif_rl.config.train import TrainConfig
from motif_rl.config.validate import check as _check


@dataclass
class DiffusionPolicyConfig:
    """Diffusion Policy baseline (recipe section ``baseline_dp:``)."""

    # transformer width (DP transformer variant: 256)
    hidden_size: int = 256
    # transformer blocks (DP transformer variant: 8)
    num_layers: int = 8
    # attention heads
    num_heads: int = 4
    # dropout in attention/MLP
    dropout: float = 0.1
    # K: DDPM diffusion steps (DP: 100)
    num_train_steps: int = 100
    # denoising steps of the DDIM sampler at inference
    ddim_steps: int = 10
    # inference sampler of the actor: "ddpm" (K steps) or "ddim"
    sampler: str = "ddim"
    # actions executed per chunk (DP: 8 of 16)
    n_action_steps: int = 8
    # fixed initial noise under DETERMINISTIC exploration
    noise_seed: int = 0
    # optimisation (paper: batch 64)
    train: TrainConfig = field(default_factory=lambda: TrainConfig(batch_size=64, epochs=60))

    def __post_init__(self):
        for name in (
            "hidden_size",
            "num_layers",
            "num_heads",
            "num_train_steps",
            "ddim_steps",
            "n_action_steps",
        ):
            _check(
                getattr(self, name) >= 1,
                f"baseline_dp.{name} must be >= 1, got {getattr(self, name)}",
            )
        _check(
            self.hidden_size % self.num_heads == 0,
            f"baseline_dp.hidden_size must be divisible by num_heads, got {self.hidden_size}, "
            f"{self.num_heads}",
        )
        _check(
            self.ddim_steps <= self.num_train_steps,
            f"baseline_dp.ddim_steps ({self.ddim_steps}) must be <= num_train_steps "
            f"({self.num_train_steps})",
        )
        _check(
            self.sampler in ("ddpm", "ddim"),
            f"baseline_dp.sampler must be 'ddpm' or 'ddim', got {self.sampler!r}",
        )
