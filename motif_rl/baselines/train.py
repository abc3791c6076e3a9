"""Train the Diffusion Policy baseline on the Stage III windows (same data, split, loop and
checkpoints as MOTIF's Stage III) and load it as the same chunk-executing TorchRL actor.

    dp = train_diffusion_policy(cfg, cpu_dp_config(), "runs/cpu/baseline_dp")
    actor = load_dp_actor(dp, "panda")            # DDIM by default; sampler="ddpm" for 100 steps
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules.tensordict_module.actors import MultiStepActorWrapper

from motif_rl import keys
from motif_rl.baselines.diffusion_policy import (
    DiffusionLoss,
    DiffusionPolicy,
    DiffusionPolicyConfig,
)
from motif_rl.config.overrides import from_dict, to_dict
from motif_rl.config.schema import RecipeConfig
from motif_rl.data.normalization import NormalizationStats
from motif_rl.distributed.context import DistContext
from motif_rl.embodiment import get_embodiment, list_embodiments
from motif_rl.policy.actor import ChunkedActor
from motif_rl.policy.modules import ActionOutput, ProprioInput
from motif_rl.policy.projectors import UnknownRobotError
from motif_rl.policy.train import make_stage3_sources, validate
from motif_rl.train.checkpoint import (
    CheckpointError,
    CheckpointManager,
    load_checkpoint,
    load_state_checked,
)
from motif_rl.train.loop import fit, resolve_device, steps_per_epoch
from motif_rl.train.provenance import run_manifest
from motif_rl.train.rng import seed_everything
from motif_rl.train.schedule import warmup_cosine_scheduler


def _build(dcfg: DiffusionPolicyConfig, shapes: dict) -> DiffusionPolicy:
    return DiffusionPolicy(
        dcfg,
        shapes["action_horizon"],
        shapes["action_dim_max"],
        shapes["proprio_dim_max"],
        shapes["num_robots"],
    )


def train_diffusion_policy(
    cfg: RecipeConfig,
    dcfg: DiffusionPolicyConfig,
    out_dir: str | Path,
    resume: bool = False,
    sources: tuple | None = None,
    progress: bool = True,
) -> Path:
    """Train the DP baseline on ``cfg.data``; returns the final checkpoint (under torchrun: DDP, rank 0 writes)."""
    from motif_rl.data.buffer import padded_dims

    tcfg, out_dir = dcfg.train, Path(out_dir)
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
    train_src, val_src = (
        sources
        if sources is not None
        else dist_ctx.main_first(
            lambda: make_stage3_sources(cfg, progress=progress and dist_ctx.is_main)
        )
    )
    generator = seed_everything(cfg.seed)
    stats = train_src.dataset.stats
    robots = sorted({e.robot for e in train_src.dataset.episodes}, key=stats.robots.index)
    p_max, a_max = padded_dims()
    shapes = {
        "robots": robots,
        "action_horizon": cfg.data.action_horizon,
        "action_dim_max": a_max,
        "proprio_dim_max": p_max,
        "num_robots": len(list_embodiments()),
    }
    policy = _build(dcfg, shapes)
    loss_module = DiffusionLoss(policy).to(device)
    schedule_steps = tcfg.epochs * steps_per_epoch(train_src.num_windows, tcfg.batch_size, dist_ctx)
    total_steps = min(schedule_steps, tcfg.max_steps) if tcfg.max_steps else schedule_steps
    optimizer = torch.optim.AdamW(
        [p for p in policy.parameters() if p.requires_grad],
        lr=tcfg.lr,
        betas=tuple(tcfg.betas),
        weight_decay=tcfg.weight_decay,
    )
    scheduler = warmup_cosine_scheduler(optimizer, schedule_steps, tcfg.warmup_ratio)
    config = {**to_dict(cfg), "baseline_dp": to_dict(dcfg)}

    def save(step: int, train_state: dict) -> Path:
        manifest = run_manifest(
            "diffusion_policy",
            cfg,
            step=step,
            total_steps=total_steps,
            num_train_windows=train_src.num_windows,
            robots=stats.robots,
            shapes=shapes,
            **dist_ctx.manifest_fields(tcfg.batch_size, tcfg.lr),
        )
        return ckpts.save(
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
        return {
            f"val/{k}": v
            for k, v in validate(
                loss_module,
                lambda b: b,
                val_src,
                cfg.seed + 2,
                tcfg.val_batches,
                tcfg.batch_size,
                device,
            ).items()
        }

    return fit(
        name="baseline_dp",
        loss_module=loss_module,
        sources=(train_src, val_src),
        tcfg=tcfg,
        config=config,
        config_prefix="baseline_dp",
        seed=cfg.seed,
        ckpts=ckpts,
        generator=generator,
        optimizer=optimizer,
        scheduler=scheduler,
        total_steps=total_steps,
        save=save,
        load_weights=load_weights,
        validate=val,
        resume=resume,
        dist_ctx=dist_ctx,
        progress=progress,
    )


class DPSampler(nn.Module):
    """Observation -> normalised chunk (B, H_a, A_max) by DDPM or DDIM; fixed noise under DETERMINISTIC."""

    def __init__(self, policy: DiffusionPolicy, robot: str, sampler: str, noise_seed: int = 0):
        super().__init__()
        self.policy, self.sampler = policy, sampler
        gen = torch.Generator().manual_seed(noise_seed)
        self.register_buffer(
            "fixed_noise", torch.randn(policy.action_horizon, policy.action_dim_max, generator=gen)
        )
        self.register_buffer(
            "dim_mask", torch.arange(policy.action_dim_max) < get_embodiment(robot).action_dim
        )

    @torch.no_grad()
    def forward(self, proprio, robot_id, tcp_pose, task_state, task_state_mask):
        B = proprio.shape[0]
        det = exploration_type() == ExplorationType.DETERMINISTIC
        noise = (
            self.fixed_noise.expand(B, -1, -1).clone()
            if det
            else torch.randn(B, *self.fixed_noise.shape, device=proprio.device)
        )
        # DETERMINISTIC: DDPM also injects no per-step noise (posterior means), as torchrl's DiffusionActor does
        out = self.policy.sample(
            proprio,
            robot_id,
            tcp_pose,
            task_state,
            task_state_mask,
            noise * self.dim_mask,
            sampler=self.sampler,
            stochastic=not det,
        )
        return out * self.dim_mask


def dp_from_checkpoint(ckpt) -> tuple[DiffusionPolicy, DiffusionPolicyConfig]:
    """The DP baseline model of a loaded checkpoint (its weights, eval mode) and its ``baseline_dp`` config."""
    if ckpt.manifest.get("stage") != "diffusion_policy":
        raise CheckpointError(
            f"{ckpt.path} is a {ckpt.manifest.get('stage')!r} checkpoint, not a Diffusion Policy baseline checkpoint"
        )
    dcfg = from_dict(DiffusionPolicyConfig, ckpt.config["baseline_dp"], prefix="baseline_dp.")
    policy = _build(dcfg, ckpt.manifest["shapes"])
    load_state_checked(policy, ckpt.submodule_state("dp"), "dp", ckpt.path)
    return policy.eval(), dcfg


def load_dp_actor(
    ckpt_dir: str | Path,
    robot: str,
    *,
    sampler: str | None = None,
    env=None,
    n_action_steps: int | None = None,
    device: str | torch.device = "cpu",
) -> ChunkedActor:
    """The DP baseline as the same chunk-executing actor as ``motif_rl.policy.load_actor``."""
    ckpt = load_checkpoint(ckpt_dir)
    policy, dcfg = dp_from_checkpoint(ckpt)
    shapes = ckpt.manifest["shapes"]
    if robot not in shapes["robots"]:
        raise UnknownRobotError(
            f"the DP baseline {ckpt.path} was trained without robot {robot!r}; it knows {', '.join(shapes['robots'])}"
        )
    spec = get_embodiment(robot)
    if env is not None and env.action_spec.shape[-1] != spec.action_dim:
        raise ValueError(
            f"the env's actions are {env.action_spec.shape[-1]}-D but {robot}'s action space is {spec.action_dim}-D: pass the env of {robot}"
        )
    stats = NormalizationStats.from_state_dict(
        ckpt.manifest["dataset"]["robots"], ckpt.normalization
    )
    H = shapes["action_horizon"]
    seq = TensorDictSequential(
        TensorDictModule(
            ProprioInput(robot, stats.proprio_normalizer(), shapes["proprio_dim_max"]),
            in_keys=[keys.PROPRIO, keys.ROBOT_ID],
            out_keys=[keys.POLICY_PROPRIO],
        ),
        TensorDictModule(
            DPSampler(policy, robot, sampler or dcfg.sampler, dcfg.noise_seed),
            in_keys=[
                keys.POLICY_PROPRIO,
                keys.ROBOT_ID,
                keys.TCP_POSE,
                keys.TASK_STATE,
                keys.TASK_STATE_MASK,
            ],
            out_keys=[keys.ACTION_CHUNK],
        ),
        TensorDictModule(
            ActionOutput(robot, stats.action_normalizer()),
            in_keys=[keys.ACTION_CHUNK, keys.ROBOT_ID],
            out_keys=[keys.POLICY_ACTION_CHUNK],
        ),
    )
    return ChunkedActor(
        MultiStepActorWrapper(
            seq,
            n_steps=H,
            action_keys=[keys.ACTION],
            chunk_keys=[keys.POLICY_ACTION_CHUNK],
            replan_interval=n_action_steps or dcfg.n_action_steps,
        )
    ).to(device)


load_actor = load_dp_actor  # the name motif_rl.eval.policies looks up for stage "diffusion_policy"
