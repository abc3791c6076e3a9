"""Train the Diffusion Policy baseline on the Stage III split (same data, split, loop and
checkpoints as MOTIF's Stage III); ``motif_rl.baselines.actor`` loads it as a TorchRL actor.

    cfg, dcfg = load_recipe_sections("cpu")
    dp = train_diffusion_policy(cfg, dcfg, "runs/cpu/baseline_dp")
    motif-rl train baseline-dp --recipe cpu baseline_dp.train.epochs=2

U-Net (``baseline_dp.arch: unet``, the default): the Stage III windows gain their observation
history (``motif_rl.data.history``; proprio and actions normalised with the training split's
min/max, also for validation), the TCP-pose / task-state min/max of the training split go into
the network's buffers, an EMA of the weights is kept after every optimiser step and saved as
``dp_ema.*`` next to ``dp.*``, and the lr warms up over ``baseline_dp.warmup_steps`` steps before
the cosine decay (the references' 500). Validation logs the raw weights' loss
(``val/loss_diffusion``) and the EMA's (``val/ema_loss_diffusion``).
"""

from __future__ import annotations

from pathlib import Path

from motif_rl import keys
from motif_rl.baselines.diffusion_policy import DiffusionLoss, build_diffusion_policy
from motif_rl.baselines.rollout_settings import ROLLOUT_KEYS
from motif_rl.checkpoint import load_state_checked
from motif_rl.config import DiffusionPolicyConfig, RecipeConfig
from motif_rl.config.overrides import to_dict
from motif_rl.data.buffer import padded_dims
from motif_rl.data.history import HistorySource
from motif_rl.data.normalization import observation_stats
from motif_rl.data.sources import make_sources
from motif_rl.embodiment import list_embodiments
from motif_rl.envs.spec import MAX_TASK_ENTITIES
from motif_rl.nn.ema import EMA
from motif_rl.rng import seed_everything
from motif_rl.train.loop import fit, validation_means
from motif_rl.train.provenance import run_manifest
from motif_rl.train.schedule import warmup_cosine_scheduler
from motif_rl.train.setup import open_stage, steps_per_epoch


def dp_shapes(cfg: RecipeConfig, dcfg: DiffusionPolicyConfig, robots: list[str]) -> dict:
    """The manifest ``shapes`` the network is built from (``build_diffusion_policy``)."""
    p_max, a_max = padded_dims()
    shapes = {
        "robots": robots,
        "action_horizon": cfg.data.action_horizon,
        "action_dim_max": a_max,
        "proprio_dim_max": p_max,
        "num_robots": len(list_embodiments()),
    }
    if dcfg.arch == "unet":
        shapes.update(
            action_horizon=dcfg.pred_horizon,
            obs_horizon=dcfg.obs_horizon,
            num_entities=MAX_TASK_ENTITIES,
        )
    return shapes


def train_diffusion_policy(
    cfg: RecipeConfig,
    dcfg: DiffusionPolicyConfig,
    out_dir: str | Path,
    resume: bool = False,
    sources: tuple | None = None,
    progress: bool = True,
) -> Path:
    """Train the DP baseline on ``cfg.data``; returns the final checkpoint (torchrun: DDP, rank 0
    writes). ``sources``: (train, validation) Stage III window sources (default: the recipe's)."""
    run = open_stage("baseline_dp", "baseline_dp", dcfg.train, cfg, out_dir, resume, progress)
    tcfg, device = run.tcfg, run.device

    # 1. Data: the Stage III windows of the same split (+ the observation history for the U-Net).
    if sources is None:
        sources = run.dist_ctx.main_first(
            lambda: make_sources(
                cfg.data, "policy", None, progress and run.is_main, tcfg.pair_balance
            )
        )
    train_src, val_src = sources
    generator = seed_everything(cfg.seed)
    stats = train_src.dataset.stats
    robots = sorted({e.robot for e in train_src.dataset.episodes}, key=stats.robots.index)
    if dcfg.arch == "unet":
        train_src, val_src = (
            HistorySource.from_window_source(s, dcfg.obs_horizon, dcfg.pred_horizon, stats)
            for s in (train_src, val_src)
        )

    # 2. One network for every robot (padded spaces, robot one-hot), epsilon-prediction loss.
    shapes = dp_shapes(cfg, dcfg, robots)
    policy = build_diffusion_policy(dcfg, shapes)
    if dcfg.arch == "unet":
        d = train_src.dataset.data
        policy.set_observation_stats(
            observation_stats(
                d[keys.TCP_POSE],
                d[keys.TASK_STATE],
                d[keys.TASK_STATE_MASK],
                d[keys.ROBOT_ID].reshape(-1),
                len(list_embodiments()),
            )
        )
    loss_module = DiffusionLoss(policy).to(device)
    ema = (
        EMA(policy, power=dcfg.ema_power, max_decay=dcfg.ema_max_decay).to(device)
        if dcfg.ema
        else None
    )

    # 3. Optimiser: AdamW; linear warm-up (warmup_steps, else train.warmup_ratio) + cosine.
    run.optimize([p for p in policy.parameters() if p.requires_grad], train_src.num_windows)
    if dcfg.warmup_steps:
        schedule_steps = tcfg.epochs * steps_per_epoch(
            train_src.num_windows, tcfg.batch_size, run.dist_ctx
        )
        run.scheduler = warmup_cosine_scheduler(
            run.optimizer, schedule_steps, dcfg.warmup_steps / schedule_steps
        )
    config = {**to_dict(cfg), "baseline_dp": to_dict(dcfg)}

    def save(step: int, train_state: dict) -> Path:
        manifest = run_manifest(
            "diffusion_policy",
            cfg,
            step=step,
            total_steps=run.total_steps,
            num_train_windows=train_src.num_windows,
            robots=stats.robots,
            shapes=shapes,
            **run.manifest_fields(),
        )
        model_state = {f"dp.{k}": v for k, v in policy.state_dict().items()}
        if ema is not None:
            model_state.update({f"dp_ema.{k}": v for k, v in ema.state_dict().items()})
        return run.ckpts.save(
            step,
            config=config,
            model_state=model_state,
            normalization=stats.state_dict(),
            manifest=manifest,
            train_state=train_state,
        )

    def load_weights(ckpt, path) -> None:
        load_state_checked(policy, ckpt.submodule_state("dp"), "dp", path)
        if ema is not None:
            load_state_checked(ema, ckpt.submodule_state("dp_ema"), "dp_ema", path)

    ema_loss = DiffusionLoss(ema.averaged).eval() if ema is not None else None

    def val() -> dict[str, float]:
        args = (val_src, cfg.seed + 2, tcfg.val_batches, tcfg.batch_size, device)
        out = {f"val/{k}": v for k, v in validation_means(loss_module, *args).items()}
        if ema_loss is not None:
            out.update({f"val/ema_{k}": v for k, v in validation_means(ema_loss, *args).items()})
        return out

    # 4-5. Resume and the shared loop (the EMA follows every optimiser step).
    return fit(
        run,
        loss_module=loss_module,
        sources=(train_src, val_src),
        config=config,
        generator=generator,
        save=save,
        load_weights=load_weights,
        validate=val,
        extra_resumable=tuple(ROLLOUT_KEYS),  # test-time settings: not part of the training
        after_step=(lambda: ema.update(policy)) if ema is not None else None,
    )
