"""The training loop every stage runs (Stage I tokenizer, II predictor, III policy, DP baseline).

Each stage's ``train_*`` opens its run (``train.setup``), builds its data, model, loss and
``save``, and then calls :func:`fit`, which owns what they share::

    resume (latest checkpoint: weights via load_weights, optimiser, scheduler, step, every RNG)
    for step in [start, total):
        batch = prepare(train_source.sample(B, generator))    # e.g. frozen Stage II conditioning
        loss  = sum of the loss module's loss_* terms          # TorchRL convention
        NaN guard -> backward -> clip -> optimiser -> after_step -> scheduler
        every log_every: train/* scalars (means over ranks)   every val_every: validate() (rank 0)
        every checkpoint_every and at the end: save (rank 0)

Under ``torchrun`` the forward runs through DDP (``motif_rl.distributed``); rank r > 0 draws
its windows from ``seed + r``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import torch
from tensordict import TensorDictBase

from motif_rl.checkpoint import Checkpoint
from motif_rl.distributed.ddp import wrap_ddp
from motif_rl.progress import progress_bar
from motif_rl.rng import capture_rng
from motif_rl.train.metrics import rank_logger
from motif_rl.train.resume import load_resume_checkpoint, restore_train_state
from motif_rl.train.setup import StageRun, steps_per_epoch


class NonFiniteLossError(RuntimeError):
    """The loss became NaN/inf; the message names the step, the last finite values and the last
    good checkpoint."""


def scalars(loss_td: TensorDictBase) -> dict[str, float]:
    """A loss module's output TensorDict as plain floats."""
    return {name: float(value.detach()) for name, value in loss_td.items()}


def loss_sum(loss_td: TensorDictBase) -> torch.Tensor:
    """Sum of the ``loss_*`` entries (TorchRL convention): what the loop back-propagates."""
    return sum(v for name, v in loss_td.items() if name.startswith("loss_"))


@torch.no_grad()
def validation_means(
    loss_module, source, seed: int, batches: int, batch_size: int, device, prepare=None
) -> dict[str, float]:
    """Mean loss terms on held-out batches (eval mode; its own generator and a fixed torch seed
    for the loss's noise, so the training RNG streams stay put). ``prepare``: as in ``fit``."""
    was = loss_module.training
    loss_module.eval()
    gen = torch.Generator().manual_seed(seed)
    state = torch.get_rng_state()
    torch.manual_seed(seed)  # the flow noise / tau (or diffusion step) of validation are fixed too
    sums: dict[str, float] = {}
    for _ in range(batches):
        batch = source.sample(batch_size, gen).to(device)
        out = scalars(loss_module(prepare(batch) if prepare is not None else batch))
        for k, v in out.items():
            sums[k] = sums.get(k, 0.0) + v / batches
    torch.set_rng_state(state)
    loss_module.train(was)
    return sums


def fit(
    run: StageRun,
    *,
    loss_module: torch.nn.Module,
    sources: tuple,
    config: dict,
    generator: torch.Generator,
    save: Callable[[int, dict], Path],
    load_weights: Callable[[Checkpoint, Path], None],
    validate: Callable[[], dict[str, float]],
    prepare: Callable[[TensorDictBase], TensorDictBase] | None = None,
    after_step: Callable[[], None] | None = None,
    postfix: Callable[[dict[str, float]], dict[str, str]] | None = None,
    find_unused_parameters: bool = True,
    extra_resumable: tuple[str, ...] = (),
) -> Path:
    """Resume, then train ``loss_module``'s trainable parameters to ``run.total_steps``; returns
    the final checkpoint.

    run: the stage's setup (``motif_rl.train.setup``: name, config section, TrainConfig, seed,
        resume, DDP context, checkpoints, optimiser + scheduler from ``run.optimize``).
    sources: (train, validation) window sources with ``sample(B, generator)`` and ``num_windows``.
    config: the checkpoint's config.json (``<prefix>.train.max_steps`` etc. may change on
        resume, nothing else may).
    save(step, train_state): write a checkpoint with ``train_state`` (step, optimiser, scheduler,
        RNGs; built here) as its resume state.
    load_weights(ckpt, path): load the stage's modules from a resumed checkpoint (and refuse one
        made with other frozen modules).
    validate(): rank 0's validation scalars, already named (``val/...``).
    prepare(batch): per-batch work outside the trained modules (frozen conditioning); default
        identity.
    after_step(): after each optimiser step (e.g. re-sync buffers changed outside autograd).
    postfix(means): extra progress-bar fields.
    extra_resumable: further config keys a resume may change (they do not alter the math).
    """
    name, tcfg, dist_ctx, ckpts = run.name, run.tcfg, run.dist_ctx, run.ckpts
    optimizer, scheduler, total_steps = run.optimizer, run.scheduler, run.total_steps
    if optimizer is None:
        raise RuntimeError(f"fit({name}): call run.optimize(params, num_windows) first")
    train_src = sources[0]
    params = [p for p in loss_module.parameters() if p.requires_grad]
    per_epoch = steps_per_epoch(train_src.num_windows, tcfg.batch_size, dist_ctx)
    val_every = tcfg.val_every or per_epoch
    ckpt_every = tcfg.checkpoint_every or per_epoch
    resumable = tuple(
        f"{run.prefix}.train.{k}" for k in ("max_steps", "num_threads", "log_every", "amp")
    ) + ("device", *extra_resumable)
    generator = dist_ctx.seed_rank(run.seed, generator)
    start_step = 0
    if run.resume:
        latest, ckpt = load_resume_checkpoint(ckpts, config, resumable)
        load_weights(ckpt, latest)
        start_step = restore_train_state(ckpt, optimizer, scheduler, generator)
        dist_ctx.restore_rank_rng(ckpt.train_state, generator, run.seed, start_step)
        if dist_ctx.is_main:
            print(f"[train {name}] resumed from {latest} at step {start_step}/{total_steps}")

    def write_checkpoint(step: int, rank_rng: list | None) -> Path:
        train_state = {
            "step": step,
            "optimizer": optimizer.state_dict(),
            "scheduler": scheduler.state_dict(),
            "rng": capture_rng(generator),
        }
        if rank_rng is not None:
            train_state["rank_rng"] = (
                rank_rng  # every rank's RNG states (a DDP resume continues each stream)
            )
        return save(step, train_state)

    train_loss = wrap_ddp(loss_module, dist_ctx, find_unused_parameters)
    dist_ctx.announce(name, tcfg.batch_size, tcfg.lr, tcfg.amp)
    logger = rank_logger(dist_ctx.is_main, ckpts.root.parent, start_step)
    device = dist_ctx.device
    last_good: tuple[int, dict[str, float]] | None = None
    final = ckpts.latest() if start_step >= total_steps else None
    t0 = time.perf_counter()
    bar = progress_bar(
        range(start_step, total_steps),
        initial=start_step,
        total=total_steps,
        desc=name,
        disable=not (run.progress and dist_ctx.is_main),
        dynamic_ncols=True,
    )
    loss_module.train()
    try:
        for step in bar:
            batch = train_src.sample(tcfg.batch_size, generator).to(device)
            if prepare is not None:
                batch = prepare(batch)
            with dist_ctx.autocast():
                loss_td = train_loss(batch)
                loss = loss_sum(loss_td)
            values = scalars(loss_td)
            if not torch.isfinite(loss):
                bad = [k for k, v in values.items() if not math.isfinite(v)]
                where = ckpts.latest()
                raise NonFiniteLossError(
                    f"loss became non-finite at step {step} (non-finite: "
                    f"{', '.join(bad) or 'total'}). "
                    + (
                        f"Last finite values (step {last_good[0]}): "
                        + ", ".join(f"{k}={v:.6g}" for k, v in last_good[1].items())
                        if last_good
                        else "No step had finished yet."
                    )
                    + f" Last good checkpoint: {where if where else 'none yet'} (not overwritten). "
                    f"Check the data for NaNs, or lower {run.prefix}.train.lr, then --resume."
                )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(
                params, tcfg.grad_clip if tcfg.grad_clip > 0 else float("inf")
            )
            optimizer.step()
            if after_step is not None:
                after_step()
            scheduler.step()
            done = step + 1
            last_good = (step, values)
            if done % tcfg.log_every == 0 or done == total_steps:
                terms = [k for k in values if k.startswith("loss_")]
                means = dist_ctx.mean(
                    {**values, "loss_total": float(loss.detach())} if len(terms) > 1 else values
                )
                row = {f"train/{k}": v for k, v in means.items()}
                row.update(
                    {
                        "train/grad_norm": float(grad_norm),
                        "train/lr": scheduler.get_last_lr()[0],
                        "train/windows_per_s": (done - start_step)
                        * dist_ctx.effective_batch_size(tcfg.batch_size)
                        / (time.perf_counter() - t0),
                    }
                )
                logger.log(done, row)
                bar.set_postfix(
                    loss=f"{sum(means[k] for k in terms):.4f}",
                    **(postfix(means) if postfix else {}),
                )
            if dist_ctx.is_main and (done % val_every == 0 or done == total_steps):
                logger.log(done, validate())
            if done % ckpt_every == 0 or done == total_steps:
                final = dist_ctx.save_on_main(write_checkpoint, done, generator)
    finally:
        bar.close()
        logger.close()
    dist_ctx.barrier()
    return final
