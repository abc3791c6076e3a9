"""Stage I training loop: the action-motif tokenizer (paper Algorithm 1, Stage I).

Readable top to bottom: data -> model + loss -> optimiser + schedule -> (resume) -> loop
(sample, loss, backward, clip, step, log, validate, checkpoint).

    motif-rl train tokenizer --recipe cpu tokenizer.train.epochs=2
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import torch
from tqdm import tqdm

from motif_rl import keys
from motif_rl.config.overrides import to_dict
from motif_rl.config.schema import RecipeConfig
from motif_rl.distributed.context import DistContext
from motif_rl.distributed.ddp import sync_from_main, wrap_ddp
from motif_rl.tokenizer.discriminator import EmbodimentDiscriminator
from motif_rl.tokenizer.loss import MotifTokenizerLoss, total_loss
from motif_rl.tokenizer.model import MotifTokenizer
from motif_rl.train.checkpoint import (
    CheckpointManager,
    load_state_checked,
)
from motif_rl.train.provenance import run_manifest
from motif_rl.train.resume import load_resume_checkpoint, restore_train_state
from motif_rl.train.rng import capture_rng, seed_everything
from motif_rl.train.schedule import warmup_cosine_scheduler
from motif_rl.train.windows import WindowSource, make_window_sources, pose_statistics

# Fields that may change between an interrupted run and its resume (they do not alter the math).
RESUMABLE_CHANGES = ("tokenizer.train.max_steps", "tokenizer.train.num_threads", "tokenizer.train.log_every", "tokenizer.train.amp", "device")


class NonFiniteLossError(RuntimeError):
    """The loss became NaN/inf; the message names the step, the last finite values and the last good checkpoint."""


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise RuntimeError(f"device={name!r} but torch sees no CUDA device: use device=cpu")
    return torch.device(name)


def _scalars(loss_td) -> dict[str, float]:
    return {name: float(value.detach()) for name, value in loss_td.items()}


@torch.no_grad()
def validate(loss_module: MotifTokenizerLoss, source: WindowSource, seed: int, batches: int, batch_size: int, device) -> dict[str, float]:
    """Mean loss terms on ``batches`` validation batches (eval mode; its own generator, so the
    training RNG streams are untouched)."""
    was_training = loss_module.training
    loss_module.eval()
    gen = torch.Generator().manual_seed(seed)
    sums: dict[str, float] = {}
    for _ in range(batches):
        out = _scalars(loss_module(source.sample(batch_size, gen).to(device)))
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
    """Train Stage I with ``cfg``; checkpoints and metrics go to ``out_dir``. Returns the final checkpoint.

    Under ``torchrun`` every rank calls this: DDP averages the gradients, each rank draws its own
    windows, rank 0 alone writes checkpoints and metrics (``motif_rl.distributed``).
    """
    stage, tcfg = cfg.tokenizer, cfg.tokenizer.train
    out_dir = Path(out_dir)
    if tcfg.num_threads:
        torch.set_num_threads(tcfg.num_threads)
    dist_ctx = DistContext.from_env(resolve_device(cfg.device), amp=tcfg.amp)  # one process, or this rank of a torchrun job
    device = dist_ctx.device
    ckpts = CheckpointManager(out_dir, keep=tcfg.keep_checkpoints)
    if not resume and ckpts.latest() is not None:
        raise FileExistsError(f"{out_dir} already holds checkpoints ({ckpts.latest().name}): pass --resume to continue it, or --out a new folder")

    # 1. Data: random window batches from the training split; a held-out split for validation.
    train_src, val_src = sources if sources is not None else dist_ctx.main_first(lambda: make_window_sources(cfg.data, cfg.seed, progress=progress and dist_ctx.is_main))
    generator = seed_everything(cfg.seed)  # torch/numpy/python seeded; `generator` draws the batches

    # 2. Model and loss. Pose statistics come from their own generator (the batch stream stays put).
    tokenizer = MotifTokenizer(stage.model, cfg.data.window_size)
    discriminator = EmbodimentDiscriminator.from_config(stage.model) if stage.loss.use_adv else None
    tokenizer.set_normalization(*pose_statistics(train_src, torch.Generator().manual_seed(cfg.seed + 3)))
    loss_module = MotifTokenizerLoss(tokenizer, discriminator, stage.loss).to(device)

    # 3. Optimiser: AdamW over encoder, codebook, decoder and discriminator; warm-up + cosine.
    #    An epoch is num_windows / (batch_size x ranks) steps.
    steps_per_epoch = max(1, math.ceil(train_src.num_windows / dist_ctx.effective_batch_size(tcfg.batch_size)))
    total_steps = tcfg.epochs * steps_per_epoch
    if tcfg.max_steps:
        total_steps = min(total_steps, tcfg.max_steps)
    schedule_steps = tcfg.epochs * steps_per_epoch  # the schedule always spans the full run
    params = [p for p in loss_module.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(params, lr=tcfg.lr, betas=tuple(tcfg.betas), weight_decay=tcfg.weight_decay)
    scheduler = warmup_cosine_scheduler(optimizer, schedule_steps, tcfg.warmup_ratio)
    val_every = tcfg.val_every or steps_per_epoch
    ckpt_every = tcfg.checkpoint_every or steps_per_epoch

    def modules_state() -> dict[str, torch.Tensor]:
        state = {f"tokenizer.{k}": v for k, v in tokenizer.state_dict().items()}
        if discriminator is not None:
            state.update({f"discriminator.{k}": v for k, v in discriminator.state_dict().items()})
        return state

    def save(step: int, rank_rng: list | None = None) -> Path:
        extra = {"distributed": dist_ctx.describe(tcfg.batch_size, tcfg.lr)} if dist_ctx.distributed else {}
        manifest = run_manifest("tokenizer", cfg, step=step, total_steps=total_steps, num_train_windows=train_src.num_windows, **extra)
        train_state = {"step": step, "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(), "rng": capture_rng(generator)}
        if rank_rng is not None:
            train_state["rank_rng"] = rank_rng  # every rank's RNG states (a DDP resume continues each stream)
        return ckpts.save(
            step,
            config=to_dict(cfg),
            model_state=modules_state(),
            normalization={"pose_mean": tokenizer.pose_mean, "pose_std": tokenizer.pose_std},
            manifest=manifest,
            train_state=train_state,
        )

    # 4. Resume: weights, optimiser, scheduler, step and every RNG from the latest checkpoint.
    #    Rank r > 0 draws from seed + r (its own windows), and resumes its own streams.
    generator = dist_ctx.seed_rank(cfg.seed, generator)
    start_step = 0
    if resume:
        latest, ckpt = load_resume_checkpoint(ckpts, to_dict(cfg), RESUMABLE_CHANGES)
        load_state_checked(tokenizer, ckpt.submodule_state("tokenizer"), "tokenizer", latest)
        if discriminator is not None:
            load_state_checked(discriminator, ckpt.submodule_state("discriminator"), "discriminator", latest)
        start_step = restore_train_state(ckpt, optimizer, scheduler, generator)
        dist_ctx.restore_rank_rng(ckpt.train_state, generator, cfg.seed, start_step)
        if dist_ctx.is_main:
            print(f"[train tokenizer] resumed from {latest} at step {start_step}/{total_steps}")

    # 5. The loop. On several ranks the training forward runs through DDP (gradients averaged in
    #    backward); logged scalars are means over the ranks; rank 0 validates, logs and saves.
    train_loss = wrap_ddp(loss_module, dist_ctx, find_unused_parameters=False)  # every weight takes part in every step
    dist_ctx.announce("tokenizer", tcfg.batch_size, tcfg.lr, tcfg.amp)
    logger = dist_ctx.logger(out_dir, start_step)
    last_good: tuple[int, dict[str, float]] | None = None
    final = ckpts.latest() if start_step >= total_steps else None
    t0 = time.perf_counter()
    bar = tqdm(range(start_step, total_steps), initial=start_step, total=total_steps, desc="tokenizer", disable=not (progress and dist_ctx.is_main), dynamic_ncols=True)
    loss_module.train()
    try:
        for step in bar:
            batch = train_src.sample(tcfg.batch_size, generator).to(device)
            with dist_ctx.autocast():
                loss_td = train_loss(batch)
                loss = total_loss(loss_td)
            values = _scalars(loss_td)
            if not torch.isfinite(loss):
                bad = [k for k, v in values.items() if not math.isfinite(v)]
                where = ckpts.latest()
                raise NonFiniteLossError(
                    f"loss became non-finite at step {step} (non-finite: {', '.join(bad) or 'total'}). "
                    + (f"Last finite values (step {last_good[0]}): " + ", ".join(f"{k}={v:.6g}" for k, v in last_good[1].items()) if last_good else "No step had finished yet.")
                    + f" Last good checkpoint: {where if where else 'none yet'} (not overwritten). "
                    "Check the data for NaNs, or lower tokenizer.train.lr, then --resume."
                )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(params, tcfg.grad_clip if tcfg.grad_clip > 0 else float("inf"))
            optimizer.step()
            sync_from_main(tokenizer.quantizer, dist_ctx)  # codebook init / dead-code re-seeding happen outside autograd
            scheduler.step()
            done = step + 1
            last_good = (step, values)

            if done % tcfg.log_every == 0 or done == total_steps:
                means = dist_ctx.mean({**values, "loss_total": float(loss.detach())})
                row = {f"train/{k}": v for k, v in means.items()}
                row.update({"train/grad_norm": float(grad_norm), "train/lr": scheduler.get_last_lr()[0], "train/windows_per_s": (done - start_step) * dist_ctx.effective_batch_size(tcfg.batch_size) / (time.perf_counter() - t0)})
                logger.log(done, row)
                bar.set_postfix(loss=f"{means['loss_total']:.4f}", recon=f"{means['loss_recon']:.4f}", ppl=f"{means['perplexity']:.1f}")
            if dist_ctx.is_main and (done % val_every == 0 or done == total_steps):
                logger.log(done, {f"val/{k}": v for k, v in validate(loss_module, val_src, cfg.seed + 2, tcfg.val_batches, tcfg.batch_size, device).items()})
            if done % ckpt_every == 0 or done == total_steps:
                final = dist_ctx.save_on_main(save, done, generator)
    finally:
        bar.close()
        logger.close()
    dist_ctx.barrier()
    return final


def batch_keys() -> list[str]:
    """Keys a Stage I batch must carry."""
    return [keys.POSE_WINDOW, keys.WINDOW_PROGRESS, keys.WINDOW_MASK, keys.ROBOT_ID, keys.INSTRUCTION_ID, keys.TASK_ID]
