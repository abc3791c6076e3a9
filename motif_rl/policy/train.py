"""Stage III training loop: the motif-conditioned flow policy (paper Algorithm 1, Stage III).

Readable top to bottom, the same shape as the Stage I loop (``motif_rl.train.tokenizer``):
data -> frozen conditioning (Stage II context + motifs) -> policy + flow loss -> optimiser +
schedule -> (resume) -> loop (sample, condition, loss, backward, clip, step, log, validate,
checkpoint). Checkpoints, RNG capture, metrics and the NaN guard are the shared ones.

    motif-rl train policy --recipe cpu --predictor runs/cpu/predictor policy.train.epochs=2
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import torch
from tqdm import tqdm

from motif_rl.config.overrides import to_dict
from motif_rl.config.schema import RecipeConfig
from motif_rl.distributed.context import DistContext
from motif_rl.distributed.ddp import wrap_ddp
from motif_rl.policy.conditioning import Conditioning, condition
from motif_rl.policy.config import PolicyStageConfig
from motif_rl.policy.flow import FlowMatching
from motif_rl.policy.loss import FlowPolicyLoss
from motif_rl.policy.model import MotifFlowPolicy, PolicyShapes
from motif_rl.train.checkpoint import (
    CheckpointError,
    CheckpointManager,
    load_state_checked,
)
from motif_rl.train.provenance import run_manifest
from motif_rl.train.resume import load_resume_checkpoint, restore_train_state
from motif_rl.train.rng import capture_rng, seed_everything
from motif_rl.train.schedule import warmup_cosine_scheduler
from motif_rl.train.tokenizer import NonFiniteLossError, resolve_device


class StageIIIWindowSource:
    """``WindowSource`` over ``motif_rl.data.windows.StageIIIWindows`` drawing from the loop's generator."""

    def __init__(self, dataset, window: int, action_horizon: int, ktc: bool):
        self.dataset, self.window, self.action_horizon, self.ktc = dataset, window, action_horizon, ktc
        self._samplers: dict[int, object] = {}
        from motif_rl.data.windows import StageIIIWindows

        self._cls = StageIIIWindows
        self.num_windows = len(dataset) - dataset.num_episodes

    def sample(self, batch_size: int, generator: torch.Generator):
        sampler = self._samplers.get(batch_size)
        if sampler is None:
            sampler = self._samplers[batch_size] = self._cls(self.dataset, batch_size, window=self.window, action_horizon=self.action_horizon, ktc=self.ktc)
        sampler.buffer.set_rng(generator)
        return sampler.sample()


def make_stage3_sources(cfg: RecipeConfig, progress: bool = True) -> tuple[StageIIIWindowSource, StageIIIWindowSource]:
    """(train, validation) Stage III sources for ``cfg.data`` (the same split as Stages I/II)."""
    from motif_rl.data.buffer import load_demonstrations
    from motif_rl.data.split import SplitSpec
    from motif_rl.train.windows import synthetic_dataset_dir

    data = cfg.data
    folder = synthetic_dataset_dir(data) if data.source == "synthetic" else Path(data.dataset_dir)
    if data.source == "demos" and not folder.is_dir():
        raise RuntimeError(f"data.dataset_dir={str(folder)!r} does not exist: generate demonstrations (`motif-rl demos generate`) or use data.source=synthetic")
    spec = SplitSpec(allocation=data.allocation, shots=data.shots, full_demos=data.full_demos, val_fraction=data.val_fraction)
    make = lambda subset: StageIIIWindowSource(load_demonstrations(folder, spec, subset=subset, progress=progress), data.window_size, data.action_horizon, data.ktc)  # noqa: E731
    train = make("train")
    return train, (train if data.val_fraction == 0 else make("val"))


def build_policy(pcfg: PolicyStageConfig, shapes: PolicyShapes) -> tuple[MotifFlowPolicy, FlowMatching]:
    return MotifFlowPolicy(pcfg.model, shapes, pcfg.flow.num_buckets), FlowMatching.from_config(pcfg.flow)


def policy_shapes(cfg: RecipeConfig, pcfg: PolicyStageConfig, conditioning: Conditioning, robots: list[str]) -> PolicyShapes:
    from motif_rl.data.buffer import padded_dims

    p_max, a_max = padded_dims()
    m, d_e = conditioning.motif_shape if pcfg.motif != "none" else (0, 0)
    return PolicyShapes(robots=list(robots), action_horizon=cfg.data.action_horizon, action_dim_max=a_max, proprio_dim_max=p_max, context_dim=conditioning.context_dim, motif_dim=d_e, num_motifs=m)


def _scalars(td) -> dict[str, float]:
    return {k: float(v.detach()) for k, v in td.items()}


@torch.no_grad()
def validate(loss_module, prepare, source, seed: int, batches: int, batch_size: int, device) -> dict[str, float]:
    """Mean loss on held-out batches (eval mode, own generator: the training RNG streams stay put)."""
    was = loss_module.training
    loss_module.eval()
    gen = torch.Generator().manual_seed(seed)
    state = torch.get_rng_state()
    torch.manual_seed(seed)  # the flow noise / tau of validation are fixed too
    sums: dict[str, float] = {}
    for _ in range(batches):
        for k, v in _scalars(loss_module(prepare(source.sample(batch_size, gen).to(device)))).items():
            sums[k] = sums.get(k, 0.0) + v / batches
    torch.set_rng_state(state)
    loss_module.train(was)
    return sums


def train_policy(
    cfg: RecipeConfig,
    pcfg: PolicyStageConfig,
    conditioning: Conditioning,
    out_dir: str | Path,
    resume: bool = False,
    sources: tuple | None = None,
    progress: bool = True,
) -> Path:
    """Train Stage III with ``pcfg`` on ``cfg.data``; the frozen ``conditioning`` gives context + motifs.

    Under ``torchrun`` every rank calls this (DDP; rank 0 alone writes, see ``motif_rl.distributed``).
    """
    tcfg = pcfg.train
    out_dir = Path(out_dir)
    if tcfg.num_threads:
        torch.set_num_threads(tcfg.num_threads)
    dist_ctx = DistContext.from_env(resolve_device(cfg.device), amp=tcfg.amp)  # one process, or this rank of a torchrun job
    device = dist_ctx.device
    ckpts = CheckpointManager(out_dir, keep=tcfg.keep_checkpoints)
    if not resume and ckpts.latest() is not None:
        raise FileExistsError(f"{out_dir} already holds checkpoints ({ckpts.latest().name}): pass --resume to continue it, or --out a new folder")

    # 1. Data (same split as Stages I/II) and the frozen conditioning chain.
    train_src, val_src = sources if sources is not None else dist_ctx.main_first(lambda: make_stage3_sources(cfg, progress=progress and dist_ctx.is_main))
    generator = seed_everything(cfg.seed)
    conditioning.to(device)
    cond_module = conditioning.module(pcfg.motif)
    stats = train_src.dataset.stats
    robots = sorted({e.robot for e in train_src.dataset.episodes}, key=stats.robots.index)

    # 2. Policy (projectors for every robot in the data) and its flow loss.
    shapes = policy_shapes(cfg, pcfg, conditioning, robots)
    policy, flow = build_policy(pcfg, shapes)
    loss_module = FlowPolicyLoss(policy, flow).to(device)

    # 3. Optimiser: AdamW over the policy only (Stage I/II frozen); warm-up + cosine.
    #    An epoch is num_windows / (batch_size x ranks) steps.
    steps_per_epoch = max(1, math.ceil(train_src.num_windows / dist_ctx.effective_batch_size(tcfg.batch_size)))
    schedule_steps = tcfg.epochs * steps_per_epoch
    total_steps = min(schedule_steps, tcfg.max_steps) if tcfg.max_steps else schedule_steps
    params = [p for p in policy.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(params, lr=tcfg.lr, betas=tuple(tcfg.betas), weight_decay=tcfg.weight_decay)
    scheduler = warmup_cosine_scheduler(optimizer, schedule_steps, tcfg.warmup_ratio)
    config = {**to_dict(cfg), "policy": to_dict(pcfg)}

    def save(step: int, rank_rng: list | None = None) -> Path:
        manifest = run_manifest(
            "policy", cfg, step=step, total_steps=total_steps, num_train_windows=train_src.num_windows, robots=stats.robots,
            motif=pcfg.motif, shapes=vars(shapes), conditioning=conditioning.fingerprint(),
            **({"distributed": dist_ctx.describe(tcfg.batch_size, tcfg.lr)} if dist_ctx.distributed else {}),
        )
        train_state = {"step": step, "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(), "rng": capture_rng(generator)}
        if rank_rng is not None:
            train_state["rank_rng"] = rank_rng  # every rank's RNG states (a DDP resume continues each stream)
        return ckpts.save(step, config=config, model_state={f"policy.{k}": v for k, v in policy.state_dict().items()}, normalization=stats.state_dict(), manifest=manifest, train_state=train_state)

    def fingerprint_ok(ckpt) -> bool:
        return ckpt.manifest.get("conditioning", {}).get("codebook_sha256") == conditioning.fingerprint().get("codebook_sha256")

    # 4-5. Resume (weights, optimiser, scheduler, step, every RNG) and the loop.
    return fit(
        name=f"policy ({pcfg.motif})",
        model=policy,
        loss_module=loss_module,
        prepare=lambda batch: condition(cond_module, batch),
        sources=(train_src, val_src),
        tcfg=tcfg,
        config=config,
        seed=cfg.seed,
        device=device,
        ckpts=ckpts,
        generator=generator,
        optimizer=optimizer,
        scheduler=scheduler,
        total_steps=total_steps,
        save=save,
        resume=resume,
        resume_check=fingerprint_ok,
        progress=progress,
        dist_ctx=dist_ctx,
    )


def fit(*, name, model, loss_module, prepare, sources, tcfg, config, seed, device, ckpts, generator, optimizer, scheduler, total_steps, save, resume, resume_check=None, progress=True, model_prefix="policy", loss_key="loss_flow", config_prefix="policy", dist_ctx: DistContext | None = None) -> Path:
    """The shared loop: resume, then sample -> prepare (frozen conditioning) -> loss -> step -> log / validate / checkpoint.

    ``save(step, rank_rng)`` writes a checkpoint (``rank_rng``: every rank's RNG states under DDP,
    else None); ``resume_check(ckpt)`` may refuse a checkpoint made with other frozen modules.
    Weights are stored under ``<model_prefix>.``. ``dist_ctx``: this rank of a torchrun job
    (default: one process on ``device``); rank r > 0 draws its windows from ``seed + r``.
    """
    dist_ctx = dist_ctx or DistContext(device=torch.device(device))
    train_src, val_src = sources
    params = [p for p in model.parameters() if p.requires_grad]
    steps_per_epoch = max(1, math.ceil(train_src.num_windows / dist_ctx.effective_batch_size(tcfg.batch_size)))
    val_every = tcfg.val_every or steps_per_epoch
    ckpt_every = tcfg.checkpoint_every or steps_per_epoch
    resumable = tuple(f"{config_prefix}.train.{k}" for k in ("max_steps", "num_threads", "log_every", "amp")) + ("device",)
    generator = dist_ctx.seed_rank(seed, generator)
    start_step = 0
    if resume:
        latest, ckpt = load_resume_checkpoint(ckpts, config, resumable)
        if resume_check is not None and not resume_check(ckpt):
            raise CheckpointError(f"--resume: {latest} was trained with another Stage I tokenizer / Stage II predictor than the one given")
        load_state_checked(model, ckpt.submodule_state(model_prefix), model_prefix, latest)
        start_step = restore_train_state(ckpt, optimizer, scheduler, generator)
        dist_ctx.restore_rank_rng(ckpt.train_state, generator, seed, start_step)
        if dist_ctx.is_main:
            print(f"[train {name}] resumed from {latest} at step {start_step}/{total_steps}")

    # DDP forward on several ranks; logged scalars are means over ranks; rank 0 validates, logs, saves.
    train_loss = wrap_ddp(loss_module, dist_ctx)
    dist_ctx.announce(name, tcfg.batch_size, tcfg.lr, tcfg.amp)
    logger = dist_ctx.logger(ckpts.root.parent, start_step)
    last_good = None
    final = ckpts.latest() if start_step >= total_steps else None
    t0 = time.perf_counter()
    bar = tqdm(range(start_step, total_steps), initial=start_step, total=total_steps, desc=name, disable=not (progress and dist_ctx.is_main), dynamic_ncols=True)
    loss_module.train()
    try:
        for step in bar:
            batch = prepare(train_src.sample(tcfg.batch_size, generator).to(device))
            with dist_ctx.autocast():
                loss_td = train_loss(batch)
                loss = sum(v for k, v in loss_td.items() if k.startswith("loss_"))
            values = _scalars(loss_td)
            if not torch.isfinite(loss):
                where = ckpts.latest()
                raise NonFiniteLossError(
                    f"{loss_key} became non-finite at step {step}. "
                    + (f"Last finite values (step {last_good[0]}): " + ", ".join(f"{k}={v:.6g}" for k, v in last_good[1].items()) if last_good else "No step had finished yet.")
                    + f" Last good checkpoint: {where if where else 'none yet'} (not overwritten). Check the data for NaNs, or lower {config_prefix}.train.lr, then --resume."
                )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(params, tcfg.grad_clip if tcfg.grad_clip > 0 else float("inf"))
            optimizer.step()
            scheduler.step()
            done = step + 1
            last_good = (step, values)
            if done % tcfg.log_every == 0 or done == total_steps:
                means = dist_ctx.mean(values)
                row = {f"train/{k}": v for k, v in means.items()}
                row.update({"train/grad_norm": float(grad_norm), "train/lr": scheduler.get_last_lr()[0], "train/windows_per_s": (done - start_step) * dist_ctx.effective_batch_size(tcfg.batch_size) / (time.perf_counter() - t0)})
                logger.log(done, row)
                bar.set_postfix(loss=f"{sum(v for k, v in means.items() if k.startswith('loss_')):.4f}")
            if dist_ctx.is_main and (done % val_every == 0 or done == total_steps):
                logger.log(done, {f"val/{k}": v for k, v in validate(loss_module, prepare, val_src, seed + 2, tcfg.val_batches, tcfg.batch_size, device).items()})
            if done % ckpt_every == 0 or done == total_steps:
                final = dist_ctx.save_on_main(save, done, generator)
    finally:
        bar.close()
        logger.close()
    dist_ctx.barrier()
    return final
