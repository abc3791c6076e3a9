"""Baselines trained on the same data and split as MOTIF (docs/baselines.md).

- ``unet1d``: the 1-D temporal conditional U-Net (FiLM) of Diffusion Policy;
- ``unet_policy``: the state-based Diffusion Policy around it (observation history as global
  condition, padded multi-robot spaces, diffusers' DDPM / DDIM via ``schedulers``);
- ``EMA`` (``motif_rl.nn.ema``, shared with Stage III): the exponential moving average of its
  weights that is evaluated;
- ``diffusion_policy``: the builder (``baseline_dp.arch``), the loss of both networks, and the
  transformer variant (DDPM 100 steps, DDIM few-step inference);
- ``actor``: ``load_dp_actor`` gives the same chunk-executing TorchRL actor as
  ``motif_rl.policy.load_actor`` (plus the observation history for the U-Net);
- ``rollout_settings``: the test-time settings it may be rolled out with (``baseline_dp.sampler``,
  ``ddim_steps``, ``n_action_steps``, ``noise_seed``; no retraining).

Its config is ``motif_rl.config.diffusion_policy``; its training loop
``motif_rl.train.diffusion_policy``.
"""

_LAZY = {
    "ConditionalUnet1D": "motif_rl.baselines.unet1d",
    "UNetDiffusionPolicy": "motif_rl.baselines.unet_policy",
    "EMA": "motif_rl.nn.ema",
    "DiffusionPolicy": "motif_rl.baselines.diffusion_policy",
    "DiffusionLoss": "motif_rl.baselines.diffusion_policy",
    "NoiseSchedule": "motif_rl.baselines.diffusion_policy",
    "build_diffusion_policy": "motif_rl.baselines.diffusion_policy",
    "load_dp_actor": "motif_rl.baselines.actor",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'motif_rl.baselines' has no attribute {name!r}")


__all__ = sorted(_LAZY)
