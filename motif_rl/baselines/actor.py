"""The Diffusion Policy baseline as the same chunk-executing TorchRL actor as MOTIF's.

actor = load_dp_actor(ckpt_dir, "panda")     # the checkpoint's sampler; sampler="ddim" | "ddpm"
actor = load_dp_actor(ckpt_dir, "panda", sampler="ddim", ddim_steps=16, n_action_steps=4)
                                             # test-time settings (baselines.rollout_settings)

U-Net (``baseline_dp.arch: unet``), per env step::

    td --ObservationHistory--> ("dp_history", obs keys) (B, To, ...): the last To observations,
                               all equal to the current one at is_init (as the references'
                               frame stacking starts); ("dp_history", "step") (B,) the env step
    every n_action_steps (MultiStepActorWrapper):
       --DPConditioning--> "dp_global_cond" (B, To x D_o + R)
       --ChunkSeeds--> "chunk_noise_seed" (B,) (chunk_noise.chunk_seed of noise_seed, episode, step)
       --UNetSampler--> ACTION_CHUNK (normalised, B, H - To + 1, A_max): the predicted chunk from
                        its index To - 1 on, i.e. the action at t on (ManiSkill train.py
                        ``get_action``: ``start = obs_horizon - 1``)
       --ActionOutput--> POLICY_ACTION_CHUNK --> ACTION (one per env step)

Transformer (``arch: transformer``)::

    td --ProprioInput--> POLICY_PROPRIO --DPSampler--> ACTION_CHUNK (normalised, B, H_a, A_max)
       --ActionOutput--> POLICY_ACTION_CHUNK --MultiStepActorWrapper--> ACTION (one per env step)

The evaluated weights are the EMA's (``dp_ema.*``) when the checkpoint has them and
``baseline_dp.ema`` is true. Under ``ExplorationType.DETERMINISTIC`` a rollout repeats exactly:
the U-Net draws each chunk's initial (and DDPM's step) noise from a generator seeded with
``chunk_seed(noise_seed, episode seed, env step)``, fresh for every chunk
(``motif_rl.policy.chunk_noise`` says why); the transformer uses one fixed initial noise.
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules.tensordict_module.actors import MultiStepActorWrapper

from motif_rl import keys
from motif_rl.baselines.diffusion_policy import DiffusionPolicy, build_diffusion_policy
from motif_rl.baselines.rollout_settings import with_rollout_settings
from motif_rl.baselines.unet_policy import UNetDiffusionPolicy
from motif_rl.checkpoint import CheckpointError, load_checkpoint, load_state_checked
from motif_rl.config import DiffusionPolicyConfig
from motif_rl.config.overrides import from_dict
from motif_rl.data.normalization import NormalizationStats
from motif_rl.embodiment import get_embodiment
from motif_rl.policy.actor import ChunkedActor
from motif_rl.policy.chunk_noise import (
    CHUNK_SEED,
    ChunkSeeds,
    chunk_generators,
    chunk_noise,
    count_episode_step,
)
from motif_rl.policy.modules import ActionOutput, ProprioInput
from motif_rl.policy.projectors import UnknownRobotError

HISTORY_KEY = "dp_history"  # rollout-time observation history, carried between env steps
EPISODE_STEP = (HISTORY_KEY, "step")  # (B,) int64: env steps since the episode began
GLOBAL_COND = "dp_global_cond"  # (B, G) the U-Net's FiLM condition
OBS_KEYS = (keys.PROPRIO, keys.TCP_POSE, keys.TASK_STATE, keys.TASK_STATE_MASK)


class DPSampler(nn.Module):
    """Transformer DP: observation -> normalised chunk (B, H_a, A_max) by DDPM or DDIM; fixed
    noise under DETERMINISTIC."""

    def __init__(
        self,
        policy: DiffusionPolicy,
        robot: str,
        sampler: str,
        noise_seed: int = 0,
        ddim_steps: int | None = None,
    ):
        super().__init__()
        self.policy, self.sampler, self.ddim_steps = policy, sampler, ddim_steps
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
            steps=self.ddim_steps,
            stochastic=not det,
        )
        return out * self.dim_mask


class ObservationHistory(TensorDictModuleBase):
    """Every env step: ``("dp_history", k)`` (*batch, To, ...) = the last To values of each
    observation key k, oldest first; an env at ``is_init`` starts over with To copies of its
    current observation (``haosulab/ManiSkill`` ``examples/baselines/diffusion_policy/
    diffusion_policy/make_env.py`` stacks the eval envs' observations with gymnasium's
    ``FrameStack(env, obs_horizon)``, which fills the stack with the reset observation).
    ``("dp_history", "step")`` (*batch,) counts the env steps since is_init (0 there)."""

    def __init__(self, obs_horizon: int):
        super().__init__()
        self.obs_horizon = obs_horizon
        self.in_keys = [keys.IS_INIT, *OBS_KEYS]
        self.out_keys = [(HISTORY_KEY, k) for k in OBS_KEYS] + [EPISODE_STEP]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        nb, To = td.batch_dims, self.obs_horizon
        is_init = td.get(keys.IS_INIT).reshape(td.batch_size).bool()
        for k in OBS_KEYS:
            cur = td.get(k).unsqueeze(nb)  # (*batch, 1, ...)
            fresh = cur.expand(*td.batch_size, To, *cur.shape[nb + 1 :])
            prev = td.get((HISTORY_KEY, k), None)
            if prev is None or prev.shape != fresh.shape:
                new = fresh
            else:
                shifted = torch.cat([prev.narrow(nb, 1, To - 1), cur], dim=nb)
                reset = is_init.reshape(*td.batch_size, *([1] * (fresh.ndim - nb)))
                new = torch.where(reset, fresh, shifted)
            td.set((HISTORY_KEY, k), new.clone())
        count_episode_step(td, EPISODE_STEP, is_init)
        return td


class DPConditioning(TensorDictModuleBase):
    """The U-Net's FiLM condition from the observation history (raw, robot-specific) ->
    ``"dp_global_cond"`` (B, G). Without a history (one served observation) the current
    observation stands for all To steps."""

    def __init__(self, policy: UNetDiffusionPolicy, robot: str, proprio_in: ProprioInput):
        super().__init__()
        self.policy, self.proprio_in = policy, proprio_in
        self.in_keys = [*OBS_KEYS, keys.ROBOT_ID]
        self.out_keys = [GLOBAL_COND]

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        To, B = self.policy.obs_horizon, td.batch_size[0]

        def hist(k):
            h = td.get((HISTORY_KEY, k), None)
            if h is None:
                cur = td.get(k)
                h = cur[:, None].expand(B, To, *cur.shape[1:])
            return h

        rid = td.get(keys.ROBOT_ID).reshape(-1)
        proprio = self.proprio_in(hist(keys.PROPRIO).float(), rid)  # (B, To, P_max) normalised
        cond = self.policy.global_cond(
            proprio,
            hist(keys.TCP_POSE).float(),
            hist(keys.TASK_STATE).float(),
            hist(keys.TASK_STATE_MASK),
            rid,
        )
        td.set(GLOBAL_COND, cond)
        return td


class UNetSampler(nn.Module):
    """``"dp_global_cond"`` (B, G), ``"chunk_noise_seed"`` (B,) -> the executed part of a sampled
    chunk, normalised (B, H - To + 1, A_max). Under DETERMINISTIC row b's noise comes from a
    generator seeded with its chunk seed (required: one seed for every chunk was the DDIM
    collapse, docs/baselines.md), else fresh ``torch.randn``. ddim_steps: DDIM's steps (None: the
    config's)."""

    def __init__(
        self,
        policy: UNetDiffusionPolicy,
        robot: str,
        sampler: str,
        noise_seed: int = 0,
        ddim_steps: int | None = None,
    ):
        super().__init__()
        self.policy, self.sampler, self.noise_seed = policy, sampler, noise_seed
        self.ddim_steps = ddim_steps
        self.register_buffer(
            "dim_mask", torch.arange(policy.action_dim_max) < get_embodiment(robot).action_dim
        )

    @torch.no_grad()
    def forward(self, cond: torch.Tensor, seeds: torch.Tensor | None = None) -> torch.Tensor:
        p, B = self.policy, cond.shape[0]
        shape = (p.pred_horizon, p.action_dim_max)
        gen = None
        if exploration_type() == ExplorationType.DETERMINISTIC:
            if seeds is None:
                raise ValueError(
                    "a deterministic DP rollout needs each row's chunk seed (load_dp_actor puts "
                    "ChunkSeeds before the sampler)"
                )
            gen = chunk_generators(seeds)
            noise = chunk_noise(gen, shape).to(cond.device)
        else:
            noise = torch.randn(B, *shape, device=cond.device)
        chunk = p.sample(
            cond, noise, self.dim_mask.expand(B, -1), self.sampler, self.ddim_steps, gen
        )
        return chunk[:, p.obs_horizon - 1 :] * self.dim_mask


class HistoryChunkedActor(ChunkedActor):
    """:class:`ChunkedActor` that first records the observation history every env step."""

    def __init__(self, wrapper: MultiStepActorWrapper, history: ObservationHistory):
        super().__init__(wrapper)
        self.history = history
        self.in_keys = list(dict.fromkeys([*wrapper.in_keys, *history.in_keys]))
        self.out_keys = [*wrapper.out_keys, *history.out_keys]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if keys.IS_INIT not in tensordict.keys():
            return super().forward(tensordict)  # raises the KeyError naming InitTracker
        self.history(tensordict)
        return super().forward(tensordict)


def saved_dp_config(config: dict) -> DiffusionPolicyConfig:
    """The ``baseline_dp`` config of a DP checkpoint's ``config.json`` (as a dict)."""
    saved = dict(config["baseline_dp"])
    saved.setdefault("arch", "transformer")  # checkpoints from before the U-Net
    return from_dict(DiffusionPolicyConfig, saved, prefix="baseline_dp.")


def dp_from_checkpoint(
    ckpt, weights: str = "auto"
) -> tuple[DiffusionPolicy | UNetDiffusionPolicy, DiffusionPolicyConfig]:
    """The DP baseline model of a loaded checkpoint (eval mode) and its ``baseline_dp`` config.

    weights: "auto" = the EMA's when the checkpoint has them and ``baseline_dp.ema`` is true,
    else the raw ones; "ema" | "raw" to choose (``ema`` on a checkpoint without an EMA fails).
    """
    if ckpt.manifest.get("stage") != "diffusion_policy":
        raise CheckpointError(
            f"{ckpt.path} is a {ckpt.manifest.get('stage')!r} checkpoint, not a Diffusion Policy "
            "baseline checkpoint"
        )
    dcfg = saved_dp_config(ckpt.config)
    policy = build_diffusion_policy(dcfg, ckpt.manifest["shapes"])
    has_ema = any(k.startswith("dp_ema.averaged.") for k in ckpt.model_state)
    if weights not in ("auto", "ema", "raw"):
        raise ValueError(f"weights must be 'auto', 'ema' or 'raw', got {weights!r}")
    if weights == "ema" and not has_ema:
        raise CheckpointError(f"{ckpt.path} holds no EMA weights (baseline_dp.ema was false)")
    use_ema = weights == "ema" or (weights == "auto" and has_ema and dcfg.ema)
    prefix = "dp_ema.averaged" if use_ema else "dp"
    load_state_checked(policy, ckpt.submodule_state(prefix), prefix, ckpt.path)
    if isinstance(policy, UNetDiffusionPolicy):
        warn_narrow_state_stats(policy, ckpt)
    return policy.eval(), dcfg


def warn_narrow_state_stats(policy: UNetDiffusionPolicy, ckpt) -> None:
    """Say when a checkpoint scales TCP-pose / task-state components by more than
    ``unet_policy.state_half_range_floor`` allows (trained before the floor): its condition
    explodes once the scene leaves the demos' range (a pushed cube that yaws)."""
    table = ckpt.robot_table
    for robot in ckpt.manifest["shapes"]["robots"]:
        narrow = policy.narrow_state_components(table.index(robot))
        if narrow:
            print(
                f"[baseline_dp] warning: {ckpt.path} normalises {robot}'s "
                f"{', '.join(narrow)} over a half-range below the floor (it was trained before "
                "motif_rl.baselines.unet_policy.state_half_range_floor): expect closed-loop "
                "failures once these leave the demos' range; retrain it",
                flush=True,
            )


def load_dp_actor(
    ckpt_dir: str | Path,
    robot: str,
    *,
    sampler: str | None = None,
    env=None,
    n_action_steps: int | None = None,
    ddim_steps: int | None = None,
    noise_seed: int | None = None,
    device: str | torch.device = "cpu",
) -> ChunkedActor:
    """The DP baseline as the same chunk-executing actor as ``motif_rl.policy.load_actor``.

    sampler, ddim_steps, n_action_steps, noise_seed: test-time settings
    (``motif_rl.baselines.rollout_settings``; None: the checkpoint's ``baseline_dp.*`` value); a
    bad value is a ConfigError naming the key and its range."""
    ckpt = load_checkpoint(ckpt_dir)
    policy, dcfg = dp_from_checkpoint(ckpt)
    shapes = ckpt.manifest["shapes"]
    dcfg = with_rollout_settings(
        dcfg,
        shapes["action_horizon"],
        sampler=sampler,
        ddim_steps=ddim_steps,
        n_action_steps=n_action_steps,
        noise_seed=noise_seed,
    )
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
    proprio_in = ProprioInput(robot, stats.proprio_normalizer(), shapes["proprio_dim_max"])
    action_out = TensorDictModule(
        ActionOutput(robot, stats.action_normalizer()),
        in_keys=[keys.ACTION_CHUNK, keys.ROBOT_ID],
        out_keys=[keys.POLICY_ACTION_CHUNK],
    )
    replan = dcfg.n_action_steps
    if isinstance(policy, UNetDiffusionPolicy):
        seq = TensorDictSequential(
            DPConditioning(policy, robot, proprio_in),
            ChunkSeeds(dcfg.noise_seed, EPISODE_STEP),
            TensorDictModule(
                UNetSampler(policy, robot, dcfg.sampler, dcfg.noise_seed, dcfg.ddim_steps),
                in_keys=[GLOBAL_COND, CHUNK_SEED],
                out_keys=[keys.ACTION_CHUNK],
            ),
            action_out,
        )
        wrapper = MultiStepActorWrapper(
            seq,
            n_steps=policy.pred_horizon - policy.obs_horizon + 1,
            action_keys=[keys.ACTION],
            chunk_keys=[keys.POLICY_ACTION_CHUNK],
            replan_interval=replan,
        )
        return HistoryChunkedActor(wrapper, ObservationHistory(policy.obs_horizon)).to(device)
    seq = TensorDictSequential(
        TensorDictModule(
            proprio_in, in_keys=[keys.PROPRIO, keys.ROBOT_ID], out_keys=[keys.POLICY_PROPRIO]
        ),
        TensorDictModule(
            DPSampler(policy, robot, dcfg.sampler, dcfg.noise_seed, dcfg.ddim_steps),
            in_keys=[
                keys.POLICY_PROPRIO,
                keys.ROBOT_ID,
                keys.TCP_POSE,
                keys.TASK_STATE,
                keys.TASK_STATE_MASK,
            ],
            out_keys=[keys.ACTION_CHUNK],
        ),
        action_out,
    )
    return ChunkedActor(
        MultiStepActorWrapper(
            seq,
            n_steps=shapes["action_horizon"],
            action_keys=[keys.ACTION],
            chunk_keys=[keys.POLICY_ACTION_CHUNK],
            replan_interval=replan,
        )
    ).to(device)
