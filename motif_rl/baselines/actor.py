"""The Diffusion Policy baseline as the same chunk-executing TorchRL actor as MOTIF's.

actor = load_dp_actor(ckpt_dir, "panda")     # DDIM by default; sampler="ddpm" for 100 steps

td --ProprioInput--> POLICY_PROPRIO --DPSampler--> ACTION_CHUNK (normalised, B, H_a, A_max)
   --ActionOutput--> POLICY_ACTION_CHUNK --MultiStepActorWrapper--> ACTION (one per env step)
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules.tensordict_module.actors import MultiStepActorWrapper

from motif_rl import keys
from motif_rl.baselines.diffusion_policy import DiffusionPolicy, build_diffusion_policy
from motif_rl.checkpoint import CheckpointError, load_checkpoint, load_state_checked
from motif_rl.config import DiffusionPolicyConfig
from motif_rl.config.overrides import from_dict
from motif_rl.data.normalization import NormalizationStats
from motif_rl.embodiment import get_embodiment
from motif_rl.policy.actor import ChunkedActor
from motif_rl.policy.modules import ActionOutput, ProprioInput
from motif_rl.policy.projectors import UnknownRobotError


class DPSampler(nn.Module):
    """Observation -> normalised chunk (B, H_a, A_max) by DDPM or DDIM; fixed noise under
    DETERMINISTIC."""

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
        # DETERMINISTIC: DDPM also injects no per-step noise (posterior means), as torchrl's
        # DiffusionActor does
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
    """The DP baseline model of a loaded checkpoint (its weights, eval mode) and its
    ``baseline_dp`` config."""
    if ckpt.manifest.get("stage") != "diffusion_policy":
        raise CheckpointError(
            f"{ckpt.path} is a {ckpt.manifest.get('stage')!r} checkpoint, not a Diffusion Policy "
            "baseline checkpoint"
        )
    dcfg = from_dict(DiffusionPolicyConfig, ckpt.config["baseline_dp"], prefix="baseline_dp.")
    policy = build_diffusion_policy(dcfg, ckpt.manifest["shapes"])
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
            f"the DP baseline {ckpt.path} was trained without robot {robot!r}; it knows "
            f"{', '.join(shapes['robots'])}"
        )
    spec = get_embodiment(robot)
    if env is not None and env.action_spec.shape[-1] != spec.action_dim:
        raise ValueError(
            f"the env's actions are {env.action_spec.shape[-1]}-D but {robot}'s action space is "
            f"{spec.action_dim}-D: pass the env of {robot}"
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
