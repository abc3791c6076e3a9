"""Stage III training loop: the motif-conditioned flow policy (paper Algorithm 1, Stage III).

Readable top to bottom, the same shape as the Stage I loop (``motif_rl.train.tokenizer``):
data -> frozen conditioning (Stage II context + motifs) -> policy + flow loss -> optimiser +
schedule -> the shared loop (``motif_rl.train.loop.fit``: resume, sample, condition, loss,
backward, clip, step, log, validate, checkpoint).

    motif-rl train policy --recipe cpu --predictor runs/cpu/predictor policy.train.epochs=2
"""

from __future__ import annotations

from pathlib import Path

import torch

from motif_rl.config.overrides import to_dict
from motif_rl.config.schema import RecipeConfig
from motif_rl.distributed.context import DistContext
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
from motif_rl.train.loop import fit, resolve_device, scalars, steps_per_epoch
from motif_rl.train.provenance import run_manifest
from motif_rl.train.rng import seed_everything
from motif_rl.train.schedule import warmup_cosine_scheduler


class StageIIIWindowSource:
    """``WindowSource`` over ``motif_rl.data.windows.StageIIIWindows`` drawing from the loop's generator."""

    def __init__(self, dataset, window: int, action_horizon: int, ktc: bool):
        self.dataset, self.window, self.action_horizon, self.ktc = (
            dataset,
            window,
            action_horizon,
            ktc,
        )
        self._samplers: dict[int, object] = {}
        from motif_rl.data.windows import StageIIIWindows

        self._cls = StageIIIWindows
        self.num_windows = len(dataset) - dataset.num_episodes

    def sample(self, batch_size: int, generator: torch.Generator):
        sampler = self._samplers.get(batch_size)
        if sampler is None:
            sampler = self._samplers[batch_size] = self._cls(
                self.dataset,
                batch_size,
                window=self.window,
                action_horizon=self.action_horizon,
                ktc=self.ktc,
            )
        sampler.buffer.set_rng(generator)
        return sampler.sample()


def make_stage3_sources(
    cfg: RecipeConfig, progress: bool = True
) -> tuple[StageIIIWindowSource, StageIIIWindowSource]:
    """(train, validation) Stage III sources for ``cfg.data`` (the same split as Stages I/II)."""
    from motif_rl.data.buffer import load_demonstrations
    from motif_rl.data.split import SplitSpec
    from motif_rl.train.windows import synthetic_dataset_dir

    data = cfg.data
    folder = synthetic_dataset_dir(data) if data.source == "synthetic" else Path(data.dataset_dir)
    if data.source == "demos" and not folder.is_dir():
        raise RuntimeError(
            f"data.dataset_dir={str(folder)!r} does not exist: generate demonstrations (`motif-rl demos generate`) or use data.source=synthetic"
        )
    spec = SplitSpec(
        allocation=data.allocation,
        shots=data.shots,
        full_demos=data.full_demos,
        val_fraction=data.val_fraction,
    )
    make = lambda subset: StageIIIWindowSource(  # noqa: E731
        load_demonstrations(folder, spec, subset=subset, progress=progress),
        data.window_size,
        data.action_horizon,
        data.ktc,
    )
    train = make("train")
    return train, (train if data.val_fraction == 0 else make("val"))


def build_policy(
    pcfg: PolicyStageConfig, shapes: PolicyShapes
) -> tuple[MotifFlowPolicy, FlowMatching]:
    return MotifFlowPolicy(pcfg.model, shapes, pcfg.flow.num_buckets), FlowMatching.from_config(
        pcfg.flow
    )


def policy_shapes(
    cfg: RecipeConfig, pcfg: PolicyStageConfig, conditioning: Conditioning, robots: list[str]
) -> PolicyShapes:
    from motif_rl.data.buffer import padded_dims

    p_max, a_max = padded_dims()
    m, d_e = conditioning.motif_shape if pcfg.motif != "none" else (0, 0)
    return PolicyShapes(
        robots=list(robots),
        action_horizon=cfg.data.action_horizon,
        action_dim_max=a_max,
        proprio_dim_max=p_max,
        context_dim=conditioning.context_dim,
        motif_dim=d_e,
        num_motifs=m,
    )


@torch.no_grad()
def validate(
    loss_module, prepare, source, seed: int, batches: int, batch_size: int, device
) -> dict[str, float]:
    """Mean loss on held-out batches (eval mode, own generator: the training RNG streams stay put)."""
    was = loss_module.training
    loss_module.eval()
    gen = torch.Generator().manual_seed(seed)
    state = torch.get_rng_state()
    torch.manual_seed(seed)  # the flow noise / tau of validation are fixed too
    sums: dict[str, float] = {}
    for _ in range(batches):
        for k, v in scalars(
            loss_module(prepare(source.sample(batch_size, gen).to(device)))
        ).items():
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
    dist_ctx = DistContext.from_env(
        resolve_device(cfg.device), amp=tcfg.amp
    )  # one process, or this rank of a torchrun job
    device = dist_ctx.device
    ckpts = CheckpointManager(out_dir, keep=tcfg.keep_checkpoints)
    if not resume and ckpts.latest() is not None:
        raise FileExistsError(
            f"{out_dir} already holds checkpoints ({ckpts.latest().name}): pass --resume to continue it, or --out a new folder"
        )

    # 1. Data (same split as Stages I/II) and the frozen conditioning chain.
    train_src, val_src = (
        sources
        if sources is not None
        else dist_ctx.main_first(
            lambda: make_stage3_sources(cfg, progress=progress and dist_ctx.is_main)
        )
    )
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
    schedule_steps = tcfg.epochs * steps_per_epoch(train_src.num_windows, tcfg.batch_size, dist_ctx)
    total_steps = min(schedule_steps, tcfg.max_steps) if tcfg.max_steps else schedule_steps
    params = [p for p in policy.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(
        params, lr=tcfg.lr, betas=tuple(tcfg.betas), weight_decay=tcfg.weight_decay
    )
    scheduler = warmup_cosine_scheduler(optimizer, schedule_steps, tcfg.warmup_ratio)
    config = {**to_dict(cfg), "policy": to_dict(pcfg)}

    def save(step: int, train_state: dict) -> Path:
        manifest = run_manifest(
            "policy",
            cfg,
            step=step,
            total_steps=total_steps,
            num_train_windows=train_src.num_windows,
            robots=stats.robots,
            motif=pcfg.motif,
            shapes=vars(shapes),
            conditioning=conditioning.fingerprint(),
            **dist_ctx.manifest_fields(tcfg.batch_size, tcfg.lr),
        )
        return ckpts.save(
            step,
            config=config,
            model_state={f"policy.{k}": v for k, v in policy.state_dict().items()},
            normalization=stats.state_dict(),
            manifest=manifest,
            train_state=train_state,
        )

    def load_weights(ckpt, path) -> None:
        if ckpt.manifest.get("conditioning", {}).get(
            "codebook_sha256"
        ) != conditioning.fingerprint().get("codebook_sha256"):
            raise CheckpointError(
                f"--resume: {path} was trained with another Stage I tokenizer / Stage II predictor than the one given"
            )
        load_state_checked(policy, ckpt.submodule_state("policy"), "policy", path)

    prepare = lambda batch: condition(cond_module, batch)  # noqa: E731  frozen Stage II context + motifs

    # 4-5. Resume (weights, optimiser, scheduler, step, every RNG) and the shared loop.
    return fit(
        name=f"policy ({pcfg.motif})",
        loss_module=loss_module,
        sources=(train_src, val_src),
        tcfg=tcfg,
        config=config,
        config_prefix="policy",
        seed=cfg.seed,
        ckpts=ckpts,
        generator=generator,
        optimizer=optimizer,
        scheduler=scheduler,
        total_steps=total_steps,
        save=save,
        load_weights=load_weights,
        validate=lambda: {
            f"val/{k}": v
            for k, v in validate(
                loss_module,
                prepare,
                val_src,
                cfg.seed + 2,
                tcfg.val_batches,
                tcfg.batch_size,
                device,
            ).items()
        },
        resume=resume,
        dist_ctx=dist_ctx,
        prepare=prepare,
        progress=progress,
    )
