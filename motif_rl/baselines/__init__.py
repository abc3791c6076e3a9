"""Baselines trained on the same data and split as MOTIF.

- ``diffusion_policy``: a state-based Diffusion Policy (Chi et al.): DDPM (100 steps, epsilon
  prediction) over action chunks, DDIM few-step inference;
- ``actor``: ``load_dp_actor`` gives the same chunk-executing TorchRL actor as
  ``motif_rl.policy.load_actor``.

Its config is ``motif_rl.config.diffusion_policy``; its training loop
``motif_rl.train.diffusion_policy``.
"""

_LAZY = {
    "DiffusionPolicy": "motif_rl.baselines.diffusion_policy",
    "DiffusionLoss": "motif_rl.baselines.diffusion_policy",
    "NoiseSchedule": "motif_rl.baselines.diffusion_policy",
    "load_dp_actor": "motif_rl.baselines.actor",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'motif_rl.baselines' has no attribute {name!r}")


__all__ = sorted(_LAZY)
