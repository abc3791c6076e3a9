"""The motif-conditioned flow-matching DiT policy v_theta (paper §4.3, Algorithm 1 Stage III).

    proprio s_t (B, P_max) --f_s^robot-->  (B, S, D)   + type[state]
    motifs z~_q (B, M, d_e) --f_k------->  (B, M, D)   + type[motif]  + pos     (absent when motif="none")
    x_tau (B, H_a, A_max)   --f_a^robot-->  (B, H_a, D) + type[action] + pos
    q_in = concat(...)       (B, S + M + H_a, D)
    context c (B, N_c, D_c) --LN-Linear--> (B, N_c, D)         cross-attended by every block
    tau (B,) --bucket-sinusoid-MLP--> cond (B, D)              adaLN of every block
    DiT(q_in, cond, c) -> last H_a tokens --g^robot--> velocity (B, H_a, A_max)

``sample`` integrates the velocity from noise (tau=0) to an action chunk (tau=1) with the
state/motif tokens and the context's key/values computed once per chunk.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from motif_rl.nn.dit import DiT
from motif_rl.nn.time_embedding import FlowTimeEmbedding
from motif_rl.policy.config import PolicyModelConfig
from motif_rl.policy.flow import FlowMatching
from motif_rl.policy.projectors import EmbodimentProjectors

STATE, MOTIF, ACTION = 0, 1, 2  # token types


@dataclass
class PolicyShapes:
    """Everything about the data a policy is built for (stored in its checkpoint)."""

    robots: list[str]  # robots with projectors (registry names)
    action_horizon: int  # H_a
    action_dim_max: int  # A_max: padded action width of the batches
    proprio_dim_max: int  # P_max: padded proprio width
    context_dim: int  # D_c: width of CONTEXT_TOKENS
    motif_dim: int  # d_e: width of MOTIF_Z_Q (0 = no motif tokens)
    num_motifs: int  # M: motif tokens (0 = no motif tokens)


class MotifFlowPolicy(nn.Module):
    """``forward(x_tau, tau, proprio, robot_id, motif, context, context_mask) -> velocity (B, H_a, A_max)``."""

    def __init__(self, cfg: PolicyModelConfig, shapes: PolicyShapes, num_buckets: int = 1000):
        super().__init__()
        self.cfg, self.shapes = cfg, shapes
        D = cfg.hidden_size
        self.uses_motifs = shapes.num_motifs > 0
        self.projectors = EmbodimentProjectors(shapes.robots, D, cfg.projector_hidden, cfg.state_tokens)
        self.motif_encoder = nn.Linear(shapes.motif_dim, D) if self.uses_motifs else None  # f_k, shared
        self.context_proj = nn.Sequential(nn.LayerNorm(shapes.context_dim), nn.Linear(shapes.context_dim, D))
        self.time_embedding = FlowTimeEmbedding(D, num_buckets, cfg.time_frequency_dim)
        self.type_embedding = nn.Parameter(torch.zeros(3, D))
        self.motif_position = nn.Parameter(torch.randn(max(shapes.num_motifs, 1), D) * 0.02)
        self.action_position = nn.Parameter(torch.randn(shapes.action_horizon, D) * 0.02)
        self.dit = DiT(D, cfg.num_layers, cfg.num_heads, cfg.mlp_ratio, cfg.dropout)
        nn.init.normal_(self.type_embedding, std=0.02)

    # -- checks ----------------------------------------------------------------------------------
    def _check(self, proprio, robot_id, motif, context, context_mask) -> None:
        s = self.shapes
        if proprio.shape[-1] != s.proprio_dim_max:
            raise ValueError(f"proprio has {proprio.shape[-1]} dims, this policy expects {s.proprio_dim_max} (zero-padded to P_max with PROPRIO_DIM_MASK)")
        if context.shape[-1] != s.context_dim:
            raise ValueError(f"context_tokens have width {context.shape[-1]}, this policy was built for {s.context_dim}: use the Stage II encoders it was trained with")
        if context_mask is not None and context_mask.shape != context.shape[:2]:
            raise ValueError(f"context_mask {tuple(context_mask.shape)} does not match context_tokens {tuple(context.shape)}")
        if self.uses_motifs:
            if motif is None:
                raise ValueError("this policy is motif-conditioned but no motif tokens (motif_z_q) were given")
            if motif.shape[1:] != (s.num_motifs, s.motif_dim):
                raise ValueError(f"motif tokens have shape {tuple(motif.shape)}, this policy expects (B, {s.num_motifs}, {s.motif_dim}): the tokenizer differs from the one it was trained with")
        self.projectors.check_robots(robot_id)

    # -- pieces ----------------------------------------------------------------------------------
    def prepare(self, proprio, robot_id, motif, context, context_mask):
        """Per-chunk work: prefix tokens (B, S [+ M], D) and the context key/value cache."""
        self._check(proprio, robot_id, motif, context, context_mask)
        prefix = [self.projectors.encode_state(proprio, robot_id) + self.type_embedding[STATE]]
        if self.uses_motifs:
            prefix.append(self.motif_encoder(motif) + self.type_embedding[MOTIF] + self.motif_position)
        cache = self.dit.context_cache(self.context_proj(context))
        return torch.cat(prefix, dim=1), cache, context_mask, robot_id

    def velocity(self, x_tau: torch.Tensor, tau: torch.Tensor, prepared) -> torch.Tensor:
        prefix, cache, context_mask, robot_id = prepared
        s = self.shapes
        if x_tau.shape[1:] != (s.action_horizon, s.action_dim_max):
            raise ValueError(f"action chunk has shape {tuple(x_tau.shape)}, this policy expects (B, {s.action_horizon}, {s.action_dim_max}) (H_a x A_max, zero-padded)")
        actions = self.projectors.encode_actions(x_tau, robot_id) + self.type_embedding[ACTION] + self.action_position
        h = self.dit(torch.cat([prefix, actions], dim=1), self.time_embedding(tau), cache, context_mask)
        return self.projectors.decode_actions(h[:, -s.action_horizon :], robot_id, s.action_dim_max)

    def forward(self, x_tau, tau, proprio, robot_id, motif, context, context_mask=None) -> torch.Tensor:
        return self.velocity(x_tau, tau, self.prepare(proprio, robot_id, motif, context, context_mask))

    @torch.no_grad()
    def sample(self, flow: FlowMatching, proprio, robot_id, motif, context, context_mask=None, noise: torch.Tensor | None = None, action_dim_mask: torch.Tensor | None = None) -> torch.Tensor:
        """An action chunk (B, H_a, A_max) in normalised units, integrated from ``noise`` (default N(0, I))."""
        s = self.shapes
        B = proprio.shape[0]
        prepared = self.prepare(proprio, robot_id, motif, context, context_mask)
        x0 = noise if noise is not None else torch.randn(B, s.action_horizon, s.action_dim_max, device=proprio.device, dtype=proprio.dtype)
        if action_dim_mask is not None:
            x0 = x0 * action_dim_mask[:, None, :].to(x0.dtype)
        return flow.integrate(lambda x, t: self.velocity(x, t, prepared), x0)
