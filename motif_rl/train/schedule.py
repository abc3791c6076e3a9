"""Learning-rate schedule: linear warm-up over the first ``warmup_ratio`` of steps, then cosine
to 0."""

from __future__ import annotations

import math

import torch


class WarmupCosine:
    """Multiplier of the peak lr at ``step`` (a picklable-free plain callable for ``LambdaLR``)."""

    def __init__(self, total_steps: int, warmup_ratio: float):
        self.total_steps = max(1, int(total_steps))
        self.warmup_steps = int(round(warmup_ratio * self.total_steps))

    def __call__(self, step: int) -> float:
        if step < self.warmup_steps:
            return (step + 1) / self.warmup_steps
        progress = (step - self.warmup_steps) / max(1, self.total_steps - self.warmup_steps)
        return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


def warmup_cosine_scheduler(
    optimizer: torch.optim.Optimizer, total_steps: int, warmup_ratio: float
) -> torch.optim.lr_scheduler.LambdaLR:
    """``LambdaLR`` over :class:`WarmupCosine` (its state is JSON-able: last_epoch, base_lrs,
    ...)."""
    return torch.optim.lr_scheduler.LambdaLR(optimizer, WarmupCosine(total_steps, warmup_ratio))
