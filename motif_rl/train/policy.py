"""Stage III training loop: the motif-conditioned flow policy (paper Algorithm 1, Stage III).

Readable top to bottom, the same shape as the Stage I loop (``motif_rl.train.tokenizer``):
data -> frozen conditioning (Stage II context + motifs) -> policy + flow loss -> optimiser +
schedule -> the shared loop (``motif_rl.train.loop.fit``: resume, sample, condition, loss,
backward, clip, step, log, validate, checkpoint).

    motif-rl train policy --recipe cpu --predictor runs/cpu/predictor policy.train.epochs=2

With ``policy.ema`` (default off, as in the released code) an exponential moving average of the
weights (``motif_rl.nn.ema``) follows every optimiser step and is saved as ``policy_ema.*`` next
to ``policy.*`` (a resume continues the same average); validation then logs the raw weights'
loss (``val/loss_flow``) and the EMA's (``val/ema_loss_flow``). ``policy.actor.weights`` picks
which weights a rollout uses (``motif_rl.policy.actor``).
"""

from __future__ import annotations

from pathlib import Path

import torch

from motif_rl.checkpoint import CheckpointError, load_state_checked
from motif_rl.config import PolicyStageConfig, RecipeConfig
from motif_rl.config.overrides import to_dict
from motif_rl.data.buffer import padded_dims
from motif_rl.data.sources import make_sources
from motif_rl.envs.spec import MAX_TASK_ENTITIES
from motif_rl.nn.ema import EMA
from motif_rl.policy.actor import EMA_PREFIX
from motif_rl.policy.conditioning import Conditioning, condition
from motif_rl.policy.flow import FlowMatching
from motif_rl.policy.loss import FlowPolicyLoss
from motif_rl.policy.model import MotifFlowPolicy, PolicyShapes
from motif_rl.policy.observation import position_statistics
from motif_rl.policy.rollout_settings import ROLLOUT_KEYS
from motif_rl.rng import seed_everything
from motif_rl.train.loop import fit, validation_means
from motif_rl.train.provenance import run_manifest
from motif_rl.train.setup import open_stage


def policy_shapes(
    cfg: RecipeConfig, pcfg: PolicyStageConfig, conditioning: Conditioning, robots: list[str]
) -> PolicyShapes:
    """The policy's sizes: robots of the data, H_a, padded dims, context and motif widths."""
    p_max, a_max = padded_dims()
    m, d_e = conditioning.motif_shape if pcfg.motif != "none" else (0, 0)
    own_state = "state" in pcfg.model.context_parts
    return PolicyShapes(
        robots=list(robots),
        action_horizon=cfg.data.action_horizon,
        action_dim_max=a_max,
        proprio_dim_max=p_max,
        context_dim=conditioning.context_dim,
        motif_dim=d_e,
        num_motifs=m,
        task_entities=MAX_TASK_ENTITIES if own_state else 0,
    )


def train_policy(
    cfg: RecipeConfig,
    pcfg: PolicyStageConfig,
    conditioning: Conditioning,
    out_dir: str | Path,
    resume: bool = False,
    sources: tuple | None = None,
    progress: bool = True,
) -> Path:
    """Train Stage III with ``pcfg`` on ``cfg.data``; the frozen ``conditioning`` gives context and
    motifs.

    Under ``torchrun`` every rank calls this (DDP; rank 0 alone writes, see
    ``motif_rl.distributed``).
    """
    run = open_stage(f"policy ({pcfg.motif})", "policy", pcfg.train, cfg, out_dir, resume, progress)
    tcfg, device = run.tcfg, run.device

    # 1. Data (same split as Stages I/II) and the frozen conditioning chain.
    if sources is None:
        sources = run.dist_ctx.main_first(
            lambda: make_sources(
                cfg.data,
                "policy",
                pcfg.model.own_cameras or None,
                progress and run.is_main,
                tcfg.pair_balance,
                cfg.tokenizer.model.gripper_channel,
            )
        )
    train_src, val_src = sources
    generator = seed_everything(cfg.seed)
    conditioning.to(device)
    cond_module = conditioning.module(pcfg.motif)
    stats = train_src.dataset.stats
    robots = sorted({e.robot for e in train_src.dataset.episodes}, key=stats.robots.index)

    # 2. Policy (projectors for every robot in the data) and its flow loss.
    shapes = policy_shapes(cfg, pcfg, conditioning, robots)
    policy = MotifFlowPolicy(pcfg.model, shapes, pcfg.flow.num_buckets)
    if policy.observation is not None:  # its own generator: the batch stream stays put
        gen = torch.Generator().manual_seed(cfg.seed + 3)
        policy.observation.set_normalization(*position_statistics(train_src, gen))
    if policy.images is not None and pcfg.model.image_init == "stage2":
        policy.images.copy_from_stage2(conditioning.context)  # a fresh start; a resume reloads
    loss_module = FlowPolicyLoss(policy, FlowMatching.from_config(pcfg.flow)).to(device)
    ema = (
        EMA(policy, power=pcfg.ema_power, max_decay=pcfg.ema_max_decay).to(device)
        if pcfg.ema
        else None
    )

    # 3. Optimiser: AdamW over the policy only (Stage I/II frozen); warm-up + cosine.
    run.optimize([p for p in policy.parameters() if p.requires_grad], train_src.num_windows)
    config = {**to_dict(cfg), "policy": to_dict(pcfg)}

    def save(step: int, train_state: dict) -> Path:
        manifest = run_manifest(
            "policy",
            cfg,
            step=step,
            total_steps=run.total_steps,
            num_train_windows=train_src.num_windows,
            robots=stats.robots,
            motif=pcfg.motif,
            shapes=vars(shapes),
            conditioning=conditioning.fingerprint(),
            **run.manifest_fields(),
        )
        model_state = {f"policy.{k}": v for k, v in policy.state_dict().items()}
        if ema is not None:
            model_state.update({f"{EMA_PREFIX}.{k}": v for k, v in ema.state_dict().items()})
        return run.ckpts.save(
            step,
            config=config,
            model_state=model_state,
            normalization=stats.state_dict(),
            manifest=manifest,
            train_state=train_state,
        )

    def load_weights(ckpt, path) -> None:
        codebook = ckpt.manifest.get("conditioning", {}).get("codebook_sha256")
        if codebook != conditioning.fingerprint().get("codebook_sha256"):
            raise CheckpointError(
                f"--resume: {path} was trained with another Stage I tokenizer / Stage II "
                "predictor than the one given"
            )
        load_state_checked(policy, ckpt.submodule_state("policy"), "policy", path)
        if ema is not None:
            state = ckpt.submodule_state(EMA_PREFIX)
            if not state:
                raise CheckpointError(
                    f"--resume: {path} holds no EMA of the weights ({EMA_PREFIX}.*), but "
                    "policy.ema is true: it was trained without one; resume with policy.ema=false "
                    "or train afresh into another folder"
                )
            load_state_checked(ema, state, EMA_PREFIX, path)

    def prepare(batch):  # frozen Stage II context + motifs
        return condition(cond_module, batch)

    ema_loss = (
        FlowPolicyLoss(ema.averaged, loss_module.flow).to(device).eval()
        if ema is not None
        else None
    )

    def val() -> dict[str, float]:
        args = (val_src, cfg.seed + 2, tcfg.val_batches, tcfg.batch_size, device, prepare)
        out = {f"val/{k}": v for k, v in validation_means(loss_module, *args).items()}
        if ema_loss is not None:  # the same batches and noise as the raw weights'
            out.update({f"val/ema_{k}": v for k, v in validation_means(ema_loss, *args).items()})
        return out

    # 4-5. Resume (weights, optimiser, scheduler, step, every RNG) and the shared loop (the EMA
    # follows every optimiser step).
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
        prepare=prepare,
        after_step=(lambda: ema.update(policy)) if ema is not None else None,
    )
