"""Train the Diffusion Policy baseline on the Stage III windows (same data, split, loop and
checkpoints as MOTIF's Stage III); ``motif_rl.baselines.actor`` loads it as a TorchRL actor.

    cfg, dcfg = load_recipe_sections("cpu")
    dp = train_diffusion_policy(cfg, dcfg, "runs/cpu/baseline_dp")
    motif-rl train baseline-dp --recipe cpu baseline_dp.train.epochs=2
"""

from __future__ import annotations

from pathlib import Path

from motif_rl.baselines.diffusion_policy import DiffusionLoss, build_diffusion_policy
from motif_rl.checkpoint import load_state_checked
from motif_rl.config import DiffusionPolicyConfig, RecipeConfig
from motif_rl.config.overrides import to_dict
from motif_rl.data.buffer import padded_dims
from motif_rl.data.sources import make_sources
from motif_rl.embodiment import list_embodiments
from motif_rl.rng import seed_everything
from motif_rl.train.loop import fit, validation_means
from motif_rl.train.provenance import run_manifest
from motif_rl.train.setup import open_stage


def train_diffusion_policy(
    cfg: RecipeConfig,
    dcfg: DiffusionPolicyConfig,
    out_dir: str | Path,
    resume: bool = False,
    sources: tuple | None = None,
    progress: bool = True,
) -> Path:
    """Train the DP baseline on ``cfg.data``; returns the final checkpoint (torchrun: DDP, rank 0
    writes)."""
    run = open_stage("baseline_dp", "baseline_dp", dcfg.train, cfg, out_dir, resume, progress)
    tcfg, device = run.tcfg, run.device

    # 1. Data: the Stage III windows of the same split.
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

    # 2. One network for every robot (padded action/proprio spaces), epsilon-prediction loss.
    p_max, a_max = padded_dims()
    shapes = {
        "robots": robots,
        "action_horizon": cfg.data.action_horizon,
        "action_dim_max": a_max,
        "proprio_dim_max": p_max,
        "num_robots": len(list_embodiments()),
    }
    policy = build_diffusion_policy(dcfg, shapes)
    loss_module = DiffusionLoss(policy).to(device)

    # 3. Optimiser: AdamW; warm-up + cosine.
    run.optimize([p for p in policy.parameters() if p.requires_grad], train_src.num_windows)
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
        return run.ckpts.save(
            step,
            config=config,
            model_state={f"dp.{k}": v for k, v in policy.state_dict().items()},
            normalization=stats.state_dict(),
            manifest=manifest,
            train_state=train_state,
        )

    def load_weights(ckpt, path) -> None:
        load_state_checked(policy, ckpt.submodule_state("dp"), "dp", path)

    def val() -> dict[str, float]:
        means = validation_means(
            loss_module, val_src, cfg.seed + 2, tcfg.val_batches, tcfg.batch_size, device
        )
        return {f"val/{k}": v for k, v in means.items()}

    # 4-5. Resume and the shared loop.
    return fit(
        run,
        loss_module=loss_module,
        sources=(train_src, val_src),
        config=config,
        generator=generator,
        save=save,
        load_weights=load_weights,
        validate=val,
    )
