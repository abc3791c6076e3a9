"""Diffusion Policy baseline (Chi et al. 2023; paper §5 / App. "Baselines"): the builder, the
loss of both networks, and the transformer network (``baseline_dp.arch: transformer``).

The default network (``arch: unet``) is the reference state-based DP, a 1-D temporal U-Net with
FiLM on the observation history: ``motif_rl.baselines.unet_policy`` (its schedule is diffusers'
DDPM/DDIM, ``motif_rl.baselines.schedulers``). The transformer variant, kept as an option::

    observation tokens: [proprio (P_max) + robot one-hot] , TCP pose , E task-state entities
        --Linear each--> (B, 2 + E, D)                                       cross-attended
    noisy chunk a_k (B, H_a, A_max) --Linear--> (B, H_a, D) + pos
        --DiT(adaLN on k)--> --Linear--> eps_hat (B, H_a, A_max)

    train : k ~ U{0..K-1}, eps ~ N(0, I), a_k = sqrt(abar_k) a_0 + sqrt(1 - abar_k) eps,
            L = masked MSE(eps_hat, eps)                         (K = 100, squared-cosine betas)
    infer : DDPM: K ancestral steps;  DDIM (eta = 0): ``ddim_steps`` evenly spaced steps

Why not torchrl's ``DiffusionActor`` / ``DiffusionBCLoss``: they denoise ONE action with an MLP
(no chunks, no padding masks, no DDIM); DP's point is the action chunk. The transformer is built
from the same ``motif_rl.nn.dit`` blocks; one shared action space padded to A_max (no
embodiment-specific projectors: the standard end-to-end BC policy). No language (as in the
paper's DP), one observation step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn
from torchrl.objectives import LossModule

from motif_rl import keys
from motif_rl.baselines.unet_policy import UNetDiffusionPolicy, UNetShapes
from motif_rl.config.diffusion_policy import DiffusionPolicyConfig
from motif_rl.data.history import HISTORY
from motif_rl.nn.dit import DiT
from motif_rl.nn.time_embedding import bucket_sinusoid
from motif_rl.policy.flow import masked_mse


def build_diffusion_policy(
    dcfg: DiffusionPolicyConfig, shapes: dict
) -> DiffusionPolicy | UNetDiffusionPolicy:
    """The ``dcfg.arch`` network for a checkpoint's ``shapes`` (action_horizon, action/proprio
    dims, num_robots; num_entities for the U-Net)."""
    if dcfg.arch == "unet":
        return UNetDiffusionPolicy(
            dcfg,
            UNetShapes(
                shapes["action_dim_max"],
                shapes["proprio_dim_max"],
                shapes["num_robots"],
                shapes.get("num_entities", 3),
            ),
        )
    return DiffusionPolicy(
        dcfg,
        shapes["action_horizon"],
        shapes["action_dim_max"],
        shapes["proprio_dim_max"],
        shapes["num_robots"],
    )


class NoiseSchedule(nn.Module):
    """DDPM with squared-cosine betas (``squaredcos_cap_v2``, DP's default), epsilon prediction;
    DDIM sampling."""

    def __init__(self, num_steps: int = 100, max_beta: float = 0.999):
        super().__init__()
        f = lambda t: math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2  # noqa: E731
        betas = torch.tensor(
            [
                min(1 - f((i + 1) / num_steps) / f(i / num_steps), max_beta)
                for i in range(num_steps)
            ],
            dtype=torch.float32,
        )
        self.num_steps = num_steps
        self.register_buffer("betas", betas)
        self.register_buffer("alphas_cumprod", torch.cumprod(1 - betas, 0))

    def add_noise(self, a0: torch.Tensor, eps: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        ab = self.alphas_cumprod[k].reshape(-1, 1, 1)
        return ab.sqrt() * a0 + (1 - ab).sqrt() * eps

    def ddpm_step(
        self, eps_hat: torch.Tensor, k: int, x: torch.Tensor, noise: torch.Tensor | None
    ) -> torch.Tensor:
        """x_k -> x_{k-1} (posterior mean + sigma_k z; z = 0 when ``noise`` is None)."""
        ab = self.alphas_cumprod[k]
        ab_prev = self.alphas_cumprod[k - 1] if k > 0 else torch.ones_like(ab)
        beta = self.betas[k]
        x0 = ((x - (1 - ab).sqrt() * eps_hat) / ab.sqrt()).clamp(-1, 1)  # DP clips the sample
        mean = (ab_prev.sqrt() * beta / (1 - ab)) * x0 + (
            (1 - beta).sqrt() * (1 - ab_prev) / (1 - ab)
        ) * x
        if k == 0 or noise is None:
            return mean
        var = (beta * (1 - ab_prev) / (1 - ab)).clamp_min(1e-20)
        return mean + var.sqrt() * noise

    def ddim_step(
        self, eps_hat: torch.Tensor, k: int, k_prev: int, x: torch.Tensor
    ) -> torch.Tensor:
        """Deterministic DDIM (eta = 0): x_k -> x_{k_prev} (k_prev = -1: the clean sample)."""
        ab = self.alphas_cumprod[k]
        ab_prev = self.alphas_cumprod[k_prev] if k_prev >= 0 else torch.ones_like(ab)
        x0 = ((x - (1 - ab).sqrt() * eps_hat) / ab.sqrt()).clamp(-1, 1)
        return ab_prev.sqrt() * x0 + (1 - ab_prev).sqrt() * eps_hat


class DiffusionPolicy(nn.Module):
    """``forward(a_k, k, proprio, robot_id, tcp_pose, task_state, task_state_mask)`` ->
    eps_hat (B, H_a, A_max)."""

    def __init__(
        self,
        cfg: DiffusionPolicyConfig,
        action_horizon: int,
        action_dim_max: int,
        proprio_dim_max: int,
        num_robots: int,
        num_entities: int = 3,
    ):
        super().__init__()
        D = cfg.hidden_size
        (
            self.cfg,
            self.action_horizon,
            self.action_dim_max,
            self.proprio_dim_max,
            self.num_robots,
        ) = cfg, action_horizon, action_dim_max, proprio_dim_max, num_robots
        self.schedule = NoiseSchedule(cfg.num_train_steps)
        self.proprio_in = nn.Linear(proprio_dim_max + num_robots, D)
        self.tcp_in = nn.Linear(7, D)
        self.entity_in = nn.Linear(7, D)
        self.obs_type = nn.Parameter(torch.randn(3, D) * 0.02)
        self.action_in = nn.Linear(action_dim_max, D)
        self.action_position = nn.Parameter(torch.randn(action_horizon, D) * 0.02)
        self.time_mlp = nn.Sequential(nn.Linear(D, D), nn.SiLU(), nn.Linear(D, D))
        self.dit = DiT(D, cfg.num_layers, cfg.num_heads, 4.0, cfg.dropout)
        self.action_out = nn.Linear(D, action_dim_max)

    def observation_tokens(self, proprio, robot_id, tcp_pose, task_state, task_state_mask):
        """(B, 2 + E, D) tokens and (B, 2 + E) mask."""
        onehot = torch.nn.functional.one_hot(robot_id.reshape(-1).long(), self.num_robots).to(
            proprio.dtype
        )
        tokens = torch.cat(
            [
                (self.proprio_in(torch.cat([proprio, onehot], -1)) + self.obs_type[0])[:, None],
                (self.tcp_in(tcp_pose) + self.obs_type[1])[:, None],
                self.entity_in(task_state) + self.obs_type[2],
            ],
            dim=1,
        )
        B = proprio.shape[0]
        mask = torch.cat(
            [torch.ones(B, 2, dtype=torch.bool, device=proprio.device), task_state_mask.bool()],
            dim=1,
        )
        return tokens, mask

    def predict_noise(self, a_k: torch.Tensor, k: torch.Tensor, context) -> torch.Tensor:
        cache, mask = context
        cond = self.time_mlp(bucket_sinusoid(k, self.cfg.hidden_size))
        h = self.dit(self.action_in(a_k) + self.action_position, cond, cache, mask)
        return self.action_out(h)

    def prepare(self, proprio, robot_id, tcp_pose, task_state, task_state_mask):
        tokens, mask = self.observation_tokens(
            proprio, robot_id, tcp_pose, task_state, task_state_mask
        )
        return self.dit.context_cache(tokens), mask

    def forward(self, a_k, k, proprio, robot_id, tcp_pose, task_state, task_state_mask):
        return self.predict_noise(
            a_k, k, self.prepare(proprio, robot_id, tcp_pose, task_state, task_state_mask)
        )

    @torch.no_grad()
    def sample(
        self,
        proprio,
        robot_id,
        tcp_pose,
        task_state,
        task_state_mask,
        noise: torch.Tensor,
        sampler: str = "ddim",
        steps: int | None = None,
        stochastic: bool = True,
    ) -> torch.Tensor:
        """A normalised chunk (B, H_a, A_max) from ``noise`` by DDPM (all K steps) or DDIM
        (``steps``)."""
        ctx = self.prepare(proprio, robot_id, tcp_pose, task_state, task_state_mask)
        sch, x, B = self.schedule, noise, noise.shape[0]
        if sampler == "ddpm":
            for k in reversed(range(sch.num_steps)):
                eps = self.predict_noise(x, torch.full((B,), k, device=x.device), ctx)
                x = sch.ddpm_step(eps, k, x, torch.randn_like(x) if stochastic else None)
            return x
        n = steps or self.cfg.ddim_steps
        ks = torch.linspace(sch.num_steps - 1, 0, n).round().long().tolist()
        for i, k in enumerate(ks):
            eps = self.predict_noise(x, torch.full((B,), k, device=x.device), ctx)
            x = sch.ddim_step(eps, k, ks[i + 1] if i + 1 < len(ks) else -1, x)
        return x


class DiffusionLoss(LossModule):
    """``loss_diffusion``: epsilon-prediction MSE over the robot's action dims, for either network.

    transformer: the Stage III window (observation at t, chunk t .. t+H_a-1, its real steps).
    unet: the history window's ``"dp"`` entries (``motif_rl.data.history``: To observations,
    the H-step chunk from t-To+1, every step a target as in the references).
    """

    @dataclass
    class _AcceptedKeys:
        action_chunk: str = keys.ACTION_CHUNK
        action_chunk_mask: str = keys.ACTION_CHUNK_MASK
        action_dim_mask: str = keys.ACTION_DIM_MASK
        proprio: str = keys.PROPRIO
        robot_id: str = keys.ROBOT_ID
        tcp_pose: str = keys.TCP_POSE
        task_state: str = keys.TASK_STATE
        task_state_mask: str = keys.TASK_STATE_MASK

    def __init__(self, policy: DiffusionPolicy | UNetDiffusionPolicy):
        super().__init__()
        self.policy = policy

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    def forward(self, td: TensorDictBase) -> TensorDict:
        if isinstance(self.policy, UNetDiffusionPolicy):
            return self._unet_loss(td)
        k_ = self.tensor_keys
        a0, dim_mask = td.get(k_.action_chunk), td.get(k_.action_dim_mask)
        eps = torch.randn_like(a0) * dim_mask[:, None, :].to(a0.dtype)
        k = torch.randint(0, self.policy.schedule.num_steps, (a0.shape[0],), device=a0.device)
        a_k = self.policy.schedule.add_noise(a0, eps, k)
        eps_hat = self.policy(
            a_k,
            k,
            td.get(k_.proprio),
            td.get(k_.robot_id),
            td.get(k_.tcp_pose),
            td.get(k_.task_state),
            td.get(k_.task_state_mask),
        )
        return TensorDict(
            {"loss_diffusion": masked_mse(eps_hat, eps, td.get(k_.action_chunk_mask), dim_mask)},
            batch_size=[],
        )

    def _unet_loss(self, td: TensorDictBase) -> TensorDict:
        k_, policy = self.tensor_keys, self.policy
        if HISTORY not in td.keys():
            raise KeyError(
                f"the U-Net DP trains on history windows (key {HISTORY!r}, "
                "motif_rl.data.history.HistorySource), not on plain Stage III windows"
            )
        h = td.get(HISTORY)
        a0, dim_mask = h.get(k_.action_chunk), td.get(k_.action_dim_mask)  # (B, H, A), (B, A)
        cond = policy.global_cond(
            h.get(k_.proprio),
            h.get(k_.tcp_pose),
            h.get(k_.task_state),
            h.get(k_.task_state_mask),
            td.get(k_.robot_id),
        )
        eps = torch.randn_like(a0) * dim_mask[:, None, :].to(a0.dtype)
        k = torch.randint(0, policy.num_steps, (a0.shape[0],), device=a0.device)
        eps_hat = policy(policy.add_noise(a0, eps, k), k, cond)
        steps = torch.ones(a0.shape[:2], dtype=torch.bool, device=a0.device)
        return TensorDict(
            {"loss_diffusion": masked_mse(eps_hat, eps, steps, dim_mask)}, batch_size=[]
        )
