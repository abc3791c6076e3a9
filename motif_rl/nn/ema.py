"""Exponential moving average of a network's weights: the DP baseline evaluates the average, and
Stage III keeps one with ``policy.ema`` (``policy.actor.weights`` picks raw or averaged).

    decay(n) = 0                                        n - 1 <= 0   (the first updates copy)
             = clip(1 - (1 + (n - 1) / inv_gamma) ** -power, min_decay, max_decay)
    theta_ema <- decay(n) theta_ema + (1 - decay(n)) theta,   n = updates so far (0, 1, ...)

The decay rule and its settings (``power: 0.75``, ``inv_gamma: 1.0``, ``min_value: 0.0``,
``max_value: 0.9999``, ``update_after_step: 0``) are ``real-stanford/diffusion_policy``
``diffusion_policy/model/diffusion/ema_model.py`` with the ``ema:`` section of
``config/train_diffusion_unet_lowdim_workspace.yaml``. (ManiSkill's ``train.py`` builds
``diffusers.training_utils.EMAModel(parameters=..., power=0.75)``, which without
``use_ema_warmup=True`` ignores ``power`` and uses (1 + n) / (10 + n) capped at 0.9999; both reach
0.999 after ~10k updates.)

Why our own ~20 lines and not diffusers' ``EMAModel``: its state is a pickled list of tensors; here
the average is a plain module whose weights and update count go into the checkpoint's
safetensors with the model's (``dp_ema.*``, ``policy_ema.*``), so a resumed run continues the
same average.
"""

from __future__ import annotations

import copy

import torch
from torch import nn


class EMA(nn.Module):
    """``update(model)`` after each optimiser step; ``averaged`` is the evaluated copy."""

    def __init__(
        self,
        model: nn.Module,
        power: float = 0.75,
        max_decay: float = 0.9999,
        inv_gamma: float = 1.0,
        min_decay: float = 0.0,
    ):
        super().__init__()
        self.averaged = copy.deepcopy(model).eval().requires_grad_(False)
        self.power, self.max_decay, self.inv_gamma, self.min_decay = (
            power,
            max_decay,
            inv_gamma,
            min_decay,
        )
        self.register_buffer("num_updates", torch.zeros((), dtype=torch.long))

    def decay(self, n: int) -> float:
        """The decay of update number ``n`` (0-based)."""
        step = max(0, n - 1)
        if step <= 0:
            return 0.0
        value = 1 - (1 + step / self.inv_gamma) ** -self.power
        return max(self.min_decay, min(value, self.max_decay))

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        d = self.decay(int(self.num_updates))
        for avg, p in zip(self.averaged.parameters(), model.parameters(), strict=True):
            if p.requires_grad:
                avg.mul_(d).add_(p.detach(), alpha=1 - d)
            else:
                avg.copy_(p)
        for avg, b in zip(self.averaged.buffers(), model.buffers(), strict=True):
            avg.copy_(b)  # normalisation stats and the like are copied, not averaged
        self.num_updates += 1

    def train(self, mode: bool = True) -> EMA:
        super().train(mode)
        self.averaged.eval()  # the average is only ever evaluated
        return self
