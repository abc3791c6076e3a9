"""The ``baseline_dp:`` section: the Diffusion Policy baseline (``run.method=diffusion-policy``).

Read by ``config.loader`` next to ``RecipeConfig`` (it is not a ``RecipeConfig`` field, so the
run and stage hashes of MOTIF recipes do not depend on it); the cpu preset sets it in
``recipes/presets/cpu.yaml``.

Two networks (``arch``): ``unet``, the state-based Diffusion Policy as Chi et al. and ManiSkill's
baseline train it (the default; docs/baselines.md gives each default's source file), and
``transformer``, the repo's earlier DiT-style variant (one observation, its own fields below).
The defaults are the references': ``haosulab/ManiSkill``
``examples/baselines/diffusion_policy/train.py`` (ManiSkill's state baseline, "MS") and
``real-stanford/diffusion_policy`` ``diffusion_policy/config/
train_diffusion_unet_lowdim_workspace.yaml`` ("DP lowdim").
"""

from __future__ import annotations

from dataclasses import dataclass, field

from motif_rl.config.train import TrainConfig
from motif_rl.config.validate import check as _check

ARCHS = ("unet", "transformer")


def _dp_train() -> TrainConfig:
    # MS Args (batch_size 1024, lr 1e-4) and its optimizer: AdamW betas (0.95, 0.999),
    # weight_decay 1e-6, no gradient clipping (DP lowdim ``optimizer:`` is the same).
    return TrainConfig(
        batch_size=1024,
        epochs=60,
        lr=1e-4,
        weight_decay=1e-6,
        betas=[0.95, 0.999],
        grad_clip=0.0,
    )


@dataclass
class UNetConfig:
    """The 1-D temporal U-Net of ``arch: unet`` (recipe section ``baseline_dp.unet:``)."""

    # width of the diffusion-step embedding (MS Args.diffusion_step_embed_dim 64; DP lowdim 256)
    diffusion_step_embed_dim: int = 64
    # channels of each U-Net level; each level but the last halves the horizon
    # (MS Args.unet_dims [64, 128, 256]; DP lowdim down_dims [256, 512, 1024])
    down_dims: list[int] = field(default_factory=lambda: [64, 128, 256])
    # temporal convolution kernel (both references: 5)
    kernel_size: int = 5
    # GroupNorm groups; every level's channels must divide by it (MS Args.n_groups 8; DP lowdim 8)
    n_groups: int = 8
    # FiLM predicts a per-channel scale and bias (true) or only a bias (DP lowdim
    # cond_predict_scale: True; MS always scale + bias)
    cond_predict_scale: bool = True

    def __post_init__(self):
        _check(
            len(self.down_dims) >= 1 and all(d >= 1 for d in self.down_dims),
            "baseline_dp.unet.down_dims must be a non-empty list of channels, got "
            f"{self.down_dims}",
        )
        _check(
            self.n_groups >= 1 and all(d % self.n_groups == 0 for d in self.down_dims),
            f"baseline_dp.unet.down_dims {self.down_dims} must all be divisible by "
            f"baseline_dp.unet.n_groups ({self.n_groups}) for GroupNorm",
        )
        _check(
            self.kernel_size >= 1 and self.kernel_size % 2 == 1,
            f"baseline_dp.unet.kernel_size must be odd (same-length convolutions), got "
            f"{self.kernel_size}",
        )
        _check(
            self.diffusion_step_embed_dim >= 4 and self.diffusion_step_embed_dim % 2 == 0,
            "baseline_dp.unet.diffusion_step_embed_dim must be even and >= 4 (sin/cos pairs), got "
            f"{self.diffusion_step_embed_dim}",
        )


@dataclass
class DiffusionPolicyConfig:
    """Diffusion Policy baseline (recipe section ``baseline_dp:``)."""

    # the noise-prediction network: "unet" (the reference DP, 1-D temporal U-Net with FiLM on the
    # observation history) or "transformer" (the earlier DiT-style variant, one observation)
    arch: str = "unet"
    # To: observations the U-Net is conditioned on, t-To+1 .. t (MS Args.obs_horizon 2;
    # DP lowdim n_obs_steps 2); the transformer uses the current one only
    obs_horizon: int = 2
    # H: actions the U-Net predicts, t-To+1 .. t+H-To (MS Args.pred_horizon 16; DP lowdim
    # horizon 16); the transformer predicts data.action_horizon from t
    pred_horizon: int = 16
    # U-Net layout (arch: unet)
    unet: UNetConfig = field(default_factory=UNetConfig)
    # transformer width (arch: transformer; DP transformer variant: 256)
    hidden_size: int = 256
    # transformer blocks (arch: transformer; DP transformer variant: 8)
    num_layers: int = 8
    # attention heads (arch: transformer)
    num_heads: int = 4
    # dropout in attention/MLP (arch: transformer)
    dropout: float = 0.1
    # K: DDPM diffusion steps (MS num_diffusion_iters 100; DP lowdim num_train_timesteps 100)
    num_train_steps: int = 100
    # denoising steps of the DDIM sampler at inference (sampler: ddim; DP's real-robot eval: 16)
    ddim_steps: int = 10
    # inference sampler of the actor: "ddpm" (all K steps, MS and DP lowdim) or "ddim"
    # (ddim_steps; about K / ddim_steps times faster on CPU)
    sampler: str = "ddpm"
    # actions executed per chunk (MS Args.act_horizon 8; DP lowdim n_action_steps 8)
    n_action_steps: int = 8
    # seed of the noise under DETERMINISTIC exploration (U-Net: each chunk's initial + DDPM step
    # noise from a generator seeded with chunk_seed(noise_seed, episode seed, env step), fresh per
    # chunk - policy/chunk_noise.py; transformer: one fixed initial noise)
    noise_seed: int = 0
    # evaluate (and save) an exponential moving average of the weights (MS and DP lowdim
    # use_ema: True); false evaluates the raw weights
    ema: bool = True
    # EMA warm-up exponent: decay = 1 - (1 + n) ** -power (DP lowdim ema.power 0.75)
    ema_power: float = 0.75
    # cap of the EMA decay (DP lowdim ema.max_value 0.9999)
    ema_max_decay: float = 0.9999
    # linear lr warm-up steps before the cosine decay (MS num_warmup_steps 500; DP lowdim
    # lr_warmup_steps 500); 0 = use train.warmup_ratio instead
    warmup_steps: int = 500
    # optimisation (MS / DP lowdim AdamW settings; batch 1024 is MS's GPU batch). A recipe's
    # `train:` section starts from TrainConfig's own defaults, so a preset spells these out
    train: TrainConfig = field(default_factory=_dp_train)

    def __post_init__(self):
        _check(
            self.arch in ARCHS,
            f"baseline_dp.arch must be one of {', '.join(ARCHS)}, got {self.arch!r}",
        )
        for name in (
            "hidden_size",
            "num_layers",
            "num_heads",
            "num_train_steps",
            "ddim_steps",
            "n_action_steps",
            "obs_horizon",
            "pred_horizon",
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
        if self.arch == "unet":
            # MS train.py: assert obs_horizon + act_horizon - 1 <= pred_horizon
            _check(
                self.obs_horizon + self.n_action_steps - 1 <= self.pred_horizon,
                f"baseline_dp.obs_horizon + n_action_steps - 1 ({self.obs_horizon} + "
                f"{self.n_action_steps} - 1) must be <= pred_horizon ({self.pred_horizon}): the "
                "executed actions start at index obs_horizon - 1 of the predicted chunk",
            )
            levels = len(self.unet.down_dims)
            _check(
                self.pred_horizon % 2 ** (levels - 1) == 0,
                f"baseline_dp.pred_horizon ({self.pred_horizon}) must be divisible by "
                f"{2 ** (levels - 1)}: the U-Net halves it at {levels - 1} of its "
                f"{levels} levels (baseline_dp.unet.down_dims)",
            )
        _check(
            self.ema_power > 0 and 0.0 <= self.ema_max_decay < 1.0,
            f"baseline_dp.ema_power must be > 0 and ema_max_decay in [0, 1), got "
            f"{self.ema_power}, {self.ema_max_decay}",
        )
        _check(
            self.warmup_steps >= 0,
            f"baseline_dp.warmup_steps must be >= 0, got {self.warmup_steps}",
        )
