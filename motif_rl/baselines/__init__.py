"""Baselines trained on the same data and split as MOTIF.

- ``diffusion_policy``: a state-based Diffusion Policy (Chi et al.): DDPM (100 steps, epsilon
  prediction) over action chunks, DDIM few-step inference; ``load_dp_actor`` gives the same
  chunk-executing TorchRL actor as ``motif_rl.policy.load_actor``.
"""

_LAZY = {
    "DiffusionPolicyConfig": "motif_rl.baselines.diffusion_policy",
    "DiffusionPolicy": "motif_rl.baselines.diffusion_policy",
    "DiffusionLoss": "motif_rl.baselines.diffusion_policy",
    "NoiseSchedule": "motif_rl.baselines.diffusion_policy",
    "train_diffusion_policy": "motif_rl.baselines.train",
    "load_dp_actor": "motif_rl.baselines.train",
    "load_actor": "motif_rl.baselines.train",  # = load_dp_actor (the eval's loader name, manifest stage "diffusion_policy")
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'motif_rl.baselines' has no attribute {name!r}")


__all__ = sorted(_LAZY)
