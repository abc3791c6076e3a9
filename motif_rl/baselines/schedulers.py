"""The U-Net DP's noise schedule and samplers: ``diffusers``' DDPM / DDIM schedulers, as both
references use them.

    train : k ~ U{0..K-1}, a_k = sqrt(abar_k) a_0 + sqrt(1 - abar_k) eps   (DDPMScheduler.add_noise)
    infer : x_K ~ N(0, I); for k in scheduler.timesteps: x <- step(eps_hat(x, k), k, x)
            DDPM: all K steps, ancestral noise (``fixed_small`` variance), x_0 clipped to [-1, 1]
            DDIM: ``ddim_steps`` steps (``leading`` spacing: K // N apart, ending at 0), eta = 0

Settings (facts of the references, not tuned here):
- DDPM: ``num_train_timesteps=100``, ``beta_schedule="squaredcos_cap_v2"``, ``clip_sample=True``,
  ``prediction_type="epsilon"`` - ``haosulab/ManiSkill`` ``examples/baselines/diffusion_policy/
  train.py`` (``Agent.__init__``; it samples with the same DDPM scheduler, all 100 steps) and
  ``real-stanford/diffusion_policy`` ``config/train_diffusion_unet_lowdim_workspace.yaml``
  (``noise_scheduler``: the same plus ``variance_type: fixed_small``, ``num_inference_steps: 100``).
- DDIM: ``set_alpha_to_one=True``, ``steps_offset=0`` - real-stanford
  ``config/train_diffusion_unet_real_image_workspace.yaml`` (its DDIM ``noise_scheduler``;
  ``eval_real_robot.py`` samples 16 DDIM steps). Its ``conda_environment.yaml`` pins
  ``diffusers=0.11.1``, whose DDIMScheduler only spaces steps "leading" (diffusers' default
  ``timestep_spacing`` still): 16 of 100 are 90, 84, .., 6, 0, the first from pure noise at
  abar_90 = 0.02. "trailing" (99, 93, .., 5) and "linspace" (99, 92, .., 0) were worse on
  held-out chunks (docs/baselines.md, issue #19): the actor keeps "leading"; ``spacing`` exists
  for that comparison (``scripts/chunk_error.py --ddim-spacing``).

A deterministic sampler is a fixed map from its initial noise: DDIM's chunk (eta = 0) carries
that noise's offset from the conditional mean, so a rollout that reused one noise for every chunk
would shift every chunk the same way (the actor draws each chunk's noise afresh:
``motif_rl.baselines.actor``).

The squared-cosine betas (Nichol & Dhariwal 2021): abar(t) = f(t) / f(0),
f(t) = cos((t / K + 0.008) / 1.008 * pi / 2) ** 2, beta_i = min(1 - abar(i+1)/abar(i), 0.999).
"""

from __future__ import annotations

from collections.abc import Callable

import torch

SAMPLERS = ("ddpm", "ddim")
DDIM_SPACINGS = ("leading", "trailing", "linspace")  # diffusers' timestep_spacing values


def ddpm_scheduler(num_train_steps: int = 100):
    """The training (and DDPM-inference) scheduler of both references."""
    from diffusers.schedulers.scheduling_ddpm import DDPMScheduler

    return DDPMScheduler(
        num_train_timesteps=num_train_steps,
        beta_schedule="squaredcos_cap_v2",
        clip_sample=True,
        prediction_type="epsilon",
        variance_type="fixed_small",
    )


def inference_scheduler(
    sampler: str, num_train_steps: int, ddim_steps: int, spacing: str = "leading"
):
    """A scheduler whose ``timesteps`` are set for ``sampler``: DDPM (all K) or DDIM
    (``ddim_steps``, spaced by ``spacing``, one of :data:`DDIM_SPACINGS`)."""
    if spacing not in DDIM_SPACINGS:
        raise ValueError(f"spacing must be one of {', '.join(DDIM_SPACINGS)}, got {spacing!r}")
    if sampler == "ddpm":
        sch = ddpm_scheduler(num_train_steps)
        sch.set_timesteps(num_train_steps)
        return sch
    if sampler != "ddim":
        raise ValueError(f"sampler must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
    from diffusers.schedulers.scheduling_ddim import DDIMScheduler

    sch = DDIMScheduler(
        num_train_timesteps=num_train_steps,
        beta_schedule="squaredcos_cap_v2",
        clip_sample=True,
        set_alpha_to_one=True,
        steps_offset=0,
        prediction_type="epsilon",
        timestep_spacing=spacing,
    )
    sch.set_timesteps(ddim_steps)
    return sch


@torch.no_grad()
def denoise(
    predict_noise: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    noise: torch.Tensor,
    scheduler,
    dim_mask: torch.Tensor,
    generator: torch.Generator | list[torch.Generator] | None = None,
) -> torch.Tensor:
    """x_K = ``noise`` (B, T, A) -> x_0 (B, T, A) with ``scheduler``'s steps.

    predict_noise(x, k (B,)) -> eps_hat (B, T, A). dim_mask (B, A) bool: padding dims past a
    robot's own action dims are held at 0 after every step. generator: the DDPM step noise, one
    generator or one per row (diffusers' ``randn_tensor``; None: torch's global RNG).
    """
    x, B = noise, noise.shape[0]
    mask = dim_mask[:, None, :].to(noise.dtype)
    kwargs = (
        {"generator": generator} if type(scheduler).__name__ == "DDPMScheduler" else {"eta": 0.0}
    )
    for k in scheduler.timesteps:
        kk = torch.full((B,), int(k), device=x.device, dtype=torch.long)
        x = scheduler.step(predict_noise(x, kk), int(k), x, **kwargs).prev_sample * mask
    return x
