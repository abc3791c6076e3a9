"""Stage I training loop: the action-motif tokenizer (paper Algorithm 1, Stage I).

Readable top to bottom: data -> model + loss -> optimiser + schedule -> the shared loop
(``motif_rl.train.loop.fit``: resume, sample, loss, backward, clip, step, log, validate,
checkpoint).

    motif-rl train tokenizer --recipe cpu tokenizer.train.epochs=2
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import torch

from motif_rl import keys
from motif_rl.checkpoint import (
    load_state_checked,
)
from motif_rl.config import RecipeConfig
from motif_rl.config.overrides import to_dict
from motif_rl.config.tokenizer import discriminator_classes
from motif_rl.data.sources import WindowSource, make_sources, pose_statistics
from motif_rl.distributed.ddp import sync_from_main
from motif_rl.rng import seed_everything
from motif_rl.tokenizer.discriminator import EmbodimentDiscriminator
from motif_rl.tokenizer.loss import MotifTokenizerLoss
from motif_rl.tokenizer.model import MotifTokenizer
from motif_rl.train.loop import fit, scalars
from motif_rl.train.provenance import run_manifest
from motif_rl.train.setup import open_stage


@torch.no_grad()
def validate(
    loss_module: MotifTokenizerLoss,
    source: WindowSource,
    seed: int,
    batches: int,
    batch_size: int,
    device,
) -> dict[str, float]:
    """Mean loss terms on ``batches`` validation batches (eval mode; its own generator, so the
    training RNG streams are untouched)."""
    was_training = loss_module.training
    loss_module.eval()
    gen = torch.Generator().manual_seed(seed)
    sums: dict[str, float] = {}
    for _ in range(batches):
        out = scalars(loss_module(source.sample(batch_size, gen).to(device)))
        out["loss_total"] = sum(v for k, v in out.items() if k.startswith("loss_"))
        for k, v in out.items():
            sums[k] = sums.get(k, 0.0) + v / batches
    loss_module.train(was_training)
    return sums


def train_tokenizer(
    cfg: RecipeConfig,
    out_dir: str | Path,
    resume: bool = False,
    sources: tuple[WindowSource, WindowSource] | None = None,
    progress: bool = True,
) -> Path:
    """Train Stage I with ``cfg``; checkpoints and metrics go to ``out_dir``. Returns the final
    checkpoint.

    Under ``torchrun`` every rank calls this: DDP averages the gradients, each rank draws its own
    windows, rank 0 alone writes checkpoints and metrics (``motif_rl.distributed``).
    """
    # The discriminator's classes are the training data's robots (checked before any data).
    disc_robots = discriminator_classes(cfg.tokenizer.model, cfg.data.allocation)
    cfg = replace(
        cfg,
        tokenizer=replace(
            cfg.tokenizer, model=replace(cfg.tokenizer.model, num_embodiments=len(disc_robots))
        ),
    )
    stage = cfg.tokenizer
    run = open_stage("tokenizer", "tokenizer", stage.train, cfg, out_dir, resume, progress)
    tcfg, device = run.tcfg, run.device

    # 1. Data: random window batches from the training split; a held-out split for validation.
    if sources is None:
        sources = run.dist_ctx.main_first(
            lambda: make_sources(
                cfg.data,
                "tokenizer",
                None,
                progress and run.is_main,
                tcfg.pair_balance,
                stage.model.gripper_channel,
            )
        )
    train_src, val_src = sources
    generator = seed_everything(cfg.seed)  # torch/numpy/python seeded; `generator` draws batches

    # 2. Model and loss. Pose statistics come from their own generator (the batch stream stays put).
    tokenizer = MotifTokenizer(stage.model, cfg.data.window_size)
    discriminator = EmbodimentDiscriminator.from_config(stage.model) if stage.loss.use_adv else None
    tokenizer.set_normalization(
        *pose_statistics(train_src, torch.Generator().manual_seed(cfg.seed + 3))
    )
    loss_module = MotifTokenizerLoss(tokenizer, discriminator, stage.loss, disc_robots).to(device)

    # 3. Optimiser: AdamW over encoder, codebook, decoder and discriminator; warm-up + cosine
    #    spanning the full run (an epoch is num_windows / (batch_size x ranks) steps).
    run.optimize([p for p in loss_module.parameters() if p.requires_grad], train_src.num_windows)

    def modules_state() -> dict[str, torch.Tensor]:
        state = {f"tokenizer.{k}": v for k, v in tokenizer.state_dict().items()}
        if discriminator is not None:
            state.update({f"discriminator.{k}": v for k, v in discriminator.state_dict().items()})
        return state

    def save(step: int, train_state: dict) -> Path:
        manifest = run_manifest(
            "tokenizer",
            cfg,
            step=step,
            total_steps=run.total_steps,
            num_train_windows=train_src.num_windows,
            discriminator_robots=disc_robots,
            **run.manifest_fields(),
        )
        return run.ckpts.save(
            step,
            config=to_dict(cfg),
            model_state=modules_state(),
            normalization={"pose_mean": tokenizer.pose_mean, "pose_std": tokenizer.pose_std},
            manifest=manifest,
            train_state=train_state,
        )

    def load_weights(ckpt, path) -> None:
        load_state_checked(tokenizer, ckpt.submodule_state("tokenizer"), "tokenizer", path)
        if discriminator is not None:
            load_state_checked(
                discriminator, ckpt.submodule_state("discriminator"), "discriminator", path
            )

    def val() -> dict[str, float]:
        means = validate(
            loss_module, val_src, cfg.seed + 2, tcfg.val_batches, tcfg.batch_size, device
        )
        return {f"val/{k}": v for k, v in means.items()}

    # 4-5. Resume (weights, optimiser, scheduler, step, every RNG) and the shared loop. After each
    #      optimiser step the codebook is re-synced from rank 0: its initialisation and dead-code
    #      re-seeding happen outside autograd. Every weight takes part in every step.
    return fit(
        run,
        loss_module=loss_module,
        sources=(train_src, val_src),
        config=to_dict(cfg),
        generator=generator,
        save=save,
        load_weights=load_weights,
        validate=val,
        after_step=lambda: sync_from_main(tokenizer.quantizer, run.dist_ctx),
        postfix=lambda m: {"recon": f"{m['loss_recon']:.4f}", "ppl": f"{m['perplexity']:.1f}"},
        find_unused_parameters=False,
    )


def batch_keys() -> list[str]:
    """Keys a Stage I batch must carry."""
    return [
        keys.POSE_WINDOW,
        keys.WINDOW_PROGRESS,
        keys.WINDOW_MASK,
        keys.ROBOT_ID,
        keys.INSTRUCTION_ID,
        keys.TASK_ID,
    ]
