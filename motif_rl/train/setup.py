"""What every stage sets up before the loop: the run folder, the process group, the optimiser.

run = open_stage("tokenizer", "tokenizer", tcfg, cfg, out_dir, resume, progress)
    torch threads, DistContext (one process or this torchrun rank), CheckpointManager,
    refuses a folder that already holds checkpoints unless resume
... the stage builds its data and model ...
run.optimize(params, train_src.num_windows)
    AdamW + linear warm-up / cosine decay spanning the whole schedule
    (tcfg.epochs x num_windows / (batch_size x ranks) steps; max_steps may stop it earlier)
fit(run, ...)                                   motif_rl.train.loop
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import torch

from motif_rl.checkpoint import CheckpointManager
from motif_rl.config import RecipeConfig, TrainConfig
from motif_rl.distributed.context import DistContext
from motif_rl.train.schedule import warmup_cosine_scheduler


def resolve_device(name: str) -> torch.device:
    """``auto`` -> cuda if available else cpu; a CUDA device without CUDA is an error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise RuntimeError(f"device={name!r} but torch sees no CUDA device: use device=cpu")
    return torch.device(name)


def steps_per_epoch(num_windows: int, batch_size: int, dist_ctx: DistContext) -> int:
    """Optimiser steps per epoch: num_windows / (batch_size x ranks), at least 1."""
    return max(1, math.ceil(num_windows / dist_ctx.effective_batch_size(batch_size)))


@dataclass
class StageRun:
    """One stage's training run: where it writes, how it is distributed, how it optimises."""

    name: str  # progress-bar and log name ("tokenizer", "policy (none)", ...)
    prefix: str  # the stage's config section ("tokenizer", "predictor", "policy", "baseline_dp")
    tcfg: TrainConfig  # the section's optimisation block
    seed: int  # the recipe seed (rank r > 0 draws windows from seed + r)
    resume: bool  # continue from the latest checkpoint in out_dir
    progress: bool  # progress bar (rank 0; motif_rl.progress)
    dist_ctx: DistContext  # one process, or this rank of a torchrun job
    ckpts: CheckpointManager  # <out_dir>/checkpoints
    optimizer: torch.optim.Optimizer | None = None  # set by optimize()
    scheduler: torch.optim.lr_scheduler.LRScheduler | None = None  # set by optimize()
    total_steps: int = 0  # steps this run trains to (set by optimize())

    @property
    def device(self) -> torch.device:
        return self.dist_ctx.device

    @property
    def is_main(self) -> bool:
        return self.dist_ctx.is_main

    def optimize(self, params, num_windows: int) -> None:
        """AdamW over ``params`` with warm-up + cosine over ``tcfg.epochs`` epochs of
        ``num_windows``."""
        tcfg = self.tcfg
        schedule_steps = tcfg.epochs * steps_per_epoch(num_windows, tcfg.batch_size, self.dist_ctx)
        self.total_steps = min(schedule_steps, tcfg.max_steps) if tcfg.max_steps else schedule_steps
        self.optimizer = torch.optim.AdamW(
            params, lr=tcfg.lr, betas=tuple(tcfg.betas), weight_decay=tcfg.weight_decay
        )
        self.scheduler = warmup_cosine_scheduler(self.optimizer, schedule_steps, tcfg.warmup_ratio)

    def manifest_fields(self) -> dict:
        """The distributed section of a checkpoint manifest (empty for one process)."""
        return self.dist_ctx.manifest_fields(self.tcfg.batch_size, self.tcfg.lr)


def open_stage(
    name: str,
    prefix: str,
    tcfg: TrainConfig,
    cfg: RecipeConfig,
    out_dir: str | Path,
    resume: bool,
    progress: bool,
) -> StageRun:
    """Set up the run of stage ``prefix`` into ``out_dir`` (see the module docstring)."""
    out_dir = Path(out_dir)
    if tcfg.num_threads:
        torch.set_num_threads(tcfg.num_threads)
    dist_ctx = DistContext.from_env(resolve_device(cfg.device), amp=tcfg.amp)
    ckpts = CheckpointManager(out_dir, keep=tcfg.keep_checkpoints)
    if not resume and ckpts.latest() is not None:
        raise FileExistsError(
            f"{out_dir} already holds checkpoints ({ckpts.latest().name}): pass --resume to "
            "continue it, or --out a new folder"
        )
    return StageRun(name, prefix, tcfg, cfg.seed, resume, progress, dist_ctx, ckpts)
