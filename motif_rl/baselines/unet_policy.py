"""The state-based Diffusion Policy (Chi et al. 2023) as ManiSkill's baseline trains it, for every
robot with one network (padded spaces + masks + a robot one-hot).

    per step s of the history (To steps, t-To+1 .. t):
        o_s = [proprio (P_max, normalised, padded), TCP pose (7), task state (E x 7) * mask,
               task-state mask (E)]        TCP pose / task state min-max normalised per robot
    global condition c = [o_{t-To+1}, ..., o_t, robot one-hot (R)]        (B, To x D_o + R)
    eps_hat = ConditionalUnet1D(a_k (B, H, A_max), k, c)                   FiLM on [emb(k), c]

    train : L = masked MSE(eps_hat, eps) over the robot's action dims, all H steps
    infer : DDPM (all K steps) or DDIM (``ddim_steps``) from N(0, I), padding dims held at 0;
            the executed chunk is steps To-1 .. H-1 (the action at t on)

The observation is flattened into FiLM's global condition as in ``haosulab/ManiSkill``
``examples/baselines/diffusion_policy/train.py`` (``obs_cond = obs_seq.flatten(start_dim=1)``)
and ``real-stanford/diffusion_policy`` ``policy/diffusion_unet_lowdim_policy.py``
(``obs_as_global_cond``). Observations and actions are in [-1, 1] per dim (min-max over the
training split: the references' ``LinearNormalizer`` ``limits`` mode; ManiSkill's actions are
already in [-1, 1]). The TCP pose / task-state normaliser lives in this module's buffers
(``obs_norm``), set once from the training split by :meth:`set_observation_stats`, with every
half-range widened to at least :data:`MIN_POSITION_HALF_RANGE` (positions) /
:data:`MIN_QUATERNION_HALF_RANGE` (quaternion components) around its centre.

Why the floor: components that hardly move in clean demos - a pushed cube's z, tilt and yaw, a
downward TCP's qx - span 1e-6 .. 1e-3 there, so plain min-max scales them by up to 1e6. The
demos' own held-out episodes stay in range (offline chunk errors look fine), but in closed loop
the first off-centre push yaws the cube by tens of degrees and the condition reaches 1e4
(panda/PushCube, demo actions replayed with 0.02 rad joint noise: cube qw at 2e4, qz 130, z 75
normalised units). The references never amplify so: ManiSkill feeds its state raw; DP's
``LinearNormalizer`` only skips ranges below 1e-4.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from motif_rl.baselines.schedulers import ddpm_scheduler, denoise, inference_scheduler
from motif_rl.baselines.unet1d import ConditionalUnet1D
from motif_rl.config.diffusion_policy import DiffusionPolicyConfig
from motif_rl.data.normalization import MIN_RANGE, EmbodimentNormalizer

MIN_POSITION_HALF_RANGE = 0.02  # m: the narrowest position half-range obs_norm may scale to +-1
MIN_QUATERNION_HALF_RANGE = 0.1  # the same for a quaternion component (~ a 12 deg rotation)
STATE_COMPONENTS = ("x", "y", "z", "qw", "qx", "qy", "qz")  # one pose of the flat state


def state_half_range_floor(num_entities: int) -> torch.Tensor:
    """(7 + 7E,) the smallest half-range of each [TCP pose, E task-state poses] component."""
    pose = torch.tensor([MIN_POSITION_HALF_RANGE] * 3 + [MIN_QUATERNION_HALF_RANGE] * 4)
    return pose.repeat(1 + num_entities)


def state_component_names(num_entities: int) -> list[str]:
    """Names of the flat state's components: "tcp.x" .. "tcp.qz", "entity0.x" .. ."""
    poses = ["tcp"] + [f"entity{e}" for e in range(num_entities)]
    return [f"{p}.{c}" for p in poses for c in STATE_COMPONENTS]


@dataclass
class UNetShapes:
    """What the network's sizes depend on besides its config (saved in the manifest)."""

    action_dim_max: int  # A_max
    proprio_dim_max: int  # P_max
    num_robots: int  # R (the one-hot's width: the robot table of the process)
    num_entities: int = 3  # E task-state rows

    @property
    def obs_dim(self) -> int:
        """D_o: one observation step, flattened."""
        return self.proprio_dim_max + 7 + 8 * self.num_entities


class UNetDiffusionPolicy(nn.Module):
    """``forward(a_k (B, H, A_max), k (B,), cond (B, G))`` -> eps_hat (B, H, A_max);
    ``global_cond(...)`` builds ``cond``; ``sample(cond, noise, dim_mask)`` a normalised chunk."""

    def __init__(self, cfg: DiffusionPolicyConfig, shapes: UNetShapes):
        super().__init__()
        self.cfg, self.shapes = cfg, shapes
        self.obs_horizon, self.pred_horizon = cfg.obs_horizon, cfg.pred_horizon
        self.action_horizon = cfg.pred_horizon  # the predicted chunk (H)
        self.action_dim_max = shapes.action_dim_max
        self.num_robots = shapes.num_robots
        E, R = shapes.num_entities, shapes.num_robots
        self.obs_norm = EmbodimentNormalizer(-torch.ones(R, 7 + 7 * E), torch.ones(R, 7 + 7 * E))
        u = cfg.unet
        self.unet = ConditionalUnet1D(
            input_dim=shapes.action_dim_max,
            global_cond_dim=cfg.obs_horizon * shapes.obs_dim + R,
            diffusion_step_embed_dim=u.diffusion_step_embed_dim,
            down_dims=u.down_dims,
            kernel_size=u.kernel_size,
            n_groups=u.n_groups,
            cond_predict_scale=u.cond_predict_scale,
        )
        self.noise_scheduler = ddpm_scheduler(cfg.num_train_steps)  # training: add_noise
        self._samplers: dict[tuple[str, int], object] = {}  # inference schedulers, built once

    @property
    def num_steps(self) -> int:
        return self.cfg.num_train_steps

    @torch.no_grad()
    def set_observation_stats(self, normalizer: EmbodimentNormalizer) -> None:
        """Set ``obs_norm`` from the training split's TCP-pose / task-state min/max (R, 7 + 7E),
        each half-range widened to at least :func:`state_half_range_floor` around its centre."""
        if normalizer.low.shape != self.obs_norm.low.shape:
            raise ValueError(
                f"observation stats are {tuple(normalizer.low.shape)}, this network expects "
                f"{tuple(self.obs_norm.low.shape)} (robots x [TCP pose, task state])"
            )
        low, high = (
            t.float().to(self.obs_norm.low.device) for t in (normalizer.low, normalizer.high)
        )
        center = (low + high) / 2
        floor = state_half_range_floor(self.shapes.num_entities).to(low.device)
        half = torch.maximum((high - low) / 2, floor)
        self.obs_norm.low.copy_(center - half)
        self.obs_norm.high.copy_(center + half)

    def narrow_state_components(self, robot_id: int) -> list[str]:
        """The state components ``obs_norm`` scales by more than the floor allows for robot
        ``robot_id`` (only a checkpoint trained before the floor has any)."""
        low, high = self.obs_norm.low[robot_id], self.obs_norm.high[robot_id]
        half = ((high - low) / 2).cpu()
        floor = state_half_range_floor(self.shapes.num_entities)
        # below MIN_RANGE / 2 the normaliser leaves a component unscaled (identity)
        narrow = (half < floor * 0.999) & (half >= MIN_RANGE / 2)
        names = state_component_names(self.shapes.num_entities)
        return [names[i] for i in narrow.nonzero().flatten().tolist()]

    def global_cond(
        self,
        proprio: torch.Tensor,
        tcp_pose: torch.Tensor,
        task_state: torch.Tensor,
        task_state_mask: torch.Tensor,
        robot_id: torch.Tensor,
    ) -> torch.Tensor:
        """History proprio (B, To, P_max) normalised, tcp_pose (B, To, 7), task_state
        (B, To, E, 7), task_state_mask (B, To, E), robot_id (B,) -> cond (B, To x D_o + R)."""
        B, To = proprio.shape[:2]
        if To != self.obs_horizon:
            raise ValueError(
                f"the DP was trained on {self.obs_horizon} observations, got a history of {To}"
            )
        rid = robot_id.reshape(-1).long()
        mask = task_state_mask.to(proprio.dtype)  # (B, To, E)
        state = torch.cat([tcp_pose.reshape(B, To, 7), task_state.reshape(B, To, -1)], dim=-1)
        state = self.obs_norm.normalize(state.to(proprio.dtype), rid)  # (B, To, 7 + 7E)
        tcp, ents = state[..., :7], state[..., 7:].reshape(B, To, -1, 7) * mask[..., None]
        obs = torch.cat([proprio, tcp, ents.reshape(B, To, -1), mask], dim=-1)  # (B, To, D_o)
        onehot = torch.nn.functional.one_hot(rid, self.num_robots).to(proprio.dtype)
        return torch.cat([obs.reshape(B, -1), onehot], dim=-1)

    def add_noise(self, a0: torch.Tensor, eps: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        """a_k = sqrt(abar_k) a_0 + sqrt(1 - abar_k) eps (diffusers' DDPMScheduler)."""
        return self.noise_scheduler.add_noise(a0, eps, k)

    def forward(self, a_k: torch.Tensor, k: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return self.unet(a_k, k, cond)

    @torch.no_grad()
    def sample(
        self,
        cond: torch.Tensor,
        noise: torch.Tensor,
        dim_mask: torch.Tensor,
        sampler: str | None = None,
        steps: int | None = None,
        generator: torch.Generator | list[torch.Generator] | None = None,
    ) -> torch.Tensor:
        """A normalised chunk (B, H, A_max) from ``noise`` (B, H, A_max); dim_mask (B, A_max).
        sampler: "ddpm" | "ddim" (default: the config's); generator: DDPM's step noise (one, or
        one per row)."""
        key = (sampler or self.cfg.sampler, steps or self.cfg.ddim_steps)
        sch = self._samplers.get(key)
        if sch is None:
            sch = self._samplers[key] = inference_scheduler(
                key[0], self.cfg.num_train_steps, key[1]
            )
        mask = dim_mask.bool()
        return denoise(
            lambda x, k: self.unet(x, k, cond),
            noise * mask[:, None, :],
            sch,
            mask,
            generator,
        )
