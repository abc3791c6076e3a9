"""The motif-conditioned flow-matching DiT policy v_theta (paper §4.3, Algorithm 1 Stage III).

    proprio s_t (B, P_max) --f_s^robot-->  (B, S, D)   + type[state]
    motifs z~_q (B, M, d_e) --f_k------->  (B, M, D)   + type[motif]  + pos
                                                      (absent when motif="none")
    x_tau (B, H_a, A_max)   --f_a^robot-->  (B, H_a, D) + type[action] + pos
    q_in = concat(...)       (B, S + M + H_a, D)
    context c (B, N_c, D_c) --LN-Linear--> (B, N_c, D)         cross-attended by every block
      c = [frozen Stage II tokens | own task-state tokens | own image tokens]
          (the parts policy.model.context names: ``policy_context``)
    tau (B,) --bucket-sinusoid-MLP--> cond (B, D)              adaLN of every block
    DiT(q_in, cond, c) -> last H_a tokens --g^robot--> velocity (B, H_a, A_max)

``sample`` integrates the velocity from noise (tau=0) to an action chunk (tau=1) with the
state/motif tokens and the context's key/values computed once per chunk. ``sample_fast`` is
the deployed path (``FlowSampler``): the same chunk up to float rounding, with the flow-time
conditioning of every integration step computed once per model and step schedule (cached
across chunks), the trunk's inference path (``DiT.infer``: fused adaLN, action tokens only
in the last block) and no per-step shape checks or module-call overhead.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from motif_rl.config.policy import PolicyModelConfig
from motif_rl.embodiment import get_embodiment, list_embodiments
from motif_rl.nn.dit import DiT
from motif_rl.nn.time_embedding import FlowTimeEmbedding
from motif_rl.policy.flow import FlowMatching
from motif_rl.policy.observation import ObservationTokens
from motif_rl.policy.projectors import EmbodimentProjectors
from motif_rl.policy.vision import ImageTokens

STATE, MOTIF, ACTION = 0, 1, 2  # token types
_STEP_MODULATION: weakref.WeakKeyDictionary = (
    weakref.WeakKeyDictionary()
)  # policy -> (key, weight versions, steps); kept off the module (not copied, pickled or saved)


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
    task_entities: int = 0  # E of TASK_STATE for the policy's own encoder (0 = none)


class MotifFlowPolicy(nn.Module):
    """``forward(x_tau, tau, proprio, robot_id, motif, context, context_mask)`` ->
    velocity (B, H_a, A_max)."""

    def __init__(self, cfg: PolicyModelConfig, shapes: PolicyShapes, num_buckets: int = 1000):
        super().__init__()
        self.cfg, self.shapes = cfg, shapes
        D = cfg.hidden_size
        self.uses_motifs = shapes.num_motifs > 0
        self.projectors = EmbodimentProjectors(
            shapes.robots, D, cfg.projector_hidden, cfg.state_tokens
        )
        self.motif_encoder = (
            nn.Linear(shapes.motif_dim, D) if self.uses_motifs else None
        )  # f_k, shared
        self.context_proj = nn.Sequential(
            nn.LayerNorm(shapes.context_dim), nn.Linear(shapes.context_dim, D)
        )
        # the policy's own tokens in the context width D_c (policy.model.context): task state
        # (context with "state") and camera images (context with "images")
        parts = cfg.context_parts
        self.observation = None
        if "state" in parts:
            if shapes.task_entities < 1:
                raise ValueError(
                    f"policy.model.context={cfg.context!r} needs the task state's entity count "
                    "(PolicyShapes.task_entities >= 1)"
                )
            self.observation = ObservationTokens(
                shapes.context_dim, cfg.state_hidden, shapes.task_entities, cfg.state_rotation
            )
        self.images = (
            ImageTokens(
                shapes.context_dim,
                cfg.image_cameras,
                cfg.image_size,
                cfg.image_channels,
                cfg.image_shift,
            )
            if "images" in parts
            else None
        )
        self.time_embedding = FlowTimeEmbedding(D, num_buckets, cfg.time_frequency_dim)
        self.type_embedding = nn.Parameter(torch.zeros(3, D))
        self.motif_position = nn.Parameter(torch.randn(max(shapes.num_motifs, 1), D) * 0.02)
        self.action_position = nn.Parameter(torch.randn(shapes.action_horizon, D) * 0.02)
        self.dit = DiT(D, cfg.num_layers, cfg.num_heads, cfg.mlp_ratio, cfg.dropout)
        nn.init.normal_(self.type_embedding, std=0.02)

    @property
    def own_context(self) -> bool:
        """Whether the policy computes (part of) its context itself (``policy_context``)."""
        return self.cfg.context != "stage2"

    @property
    def image_keys(self) -> list[str]:
        """Camera keys ``policy_context`` reads after the task-state inputs (may be empty)."""
        return list(self.images.cameras) if self.images is not None else []

    def policy_context(self, context, context_mask, task_state, task_state_mask, tcp_pose, *images):
        """What the DiT cross-attends to (B, N_p, D_c), (B, N_p): the frozen Stage II context,
        the policy's own task-state tokens and/or its own image tokens (``policy.model.context``;
        ``images`` (B, H, W, 3) in ``image_keys`` order)."""
        parts = self.cfg.context_parts
        if parts == ("stage2",):
            return context, context_mask
        tokens, masks = [], []
        if "stage2" in parts:
            if context_mask is None:
                context_mask = torch.ones(
                    context.shape[:2], dtype=torch.bool, device=context.device
                )
            tokens.append(context)
            masks.append(context_mask.bool())
        if self.observation is not None:
            t, m = self.observation(task_state, task_state_mask, tcp_pose)
            tokens.append(t)
            masks.append(m.bool())
        if self.images is not None:
            t, m = self.images(*images)
            tokens.append(t)
            masks.append(m.to(t.device))
        return torch.cat(tokens, dim=1), torch.cat(masks, dim=1)

    # -- checks ----------------------------------------------------------------------------------
    def _check(self, proprio, robot_id, motif, context, context_mask) -> None:
        s = self.shapes
        if proprio.shape[-1] != s.proprio_dim_max:
            raise ValueError(
                f"proprio has {proprio.shape[-1]} dims, this policy expects {s.proprio_dim_max} "
                "(zero-padded to P_max with PROPRIO_DIM_MASK)"
            )
        if context.shape[-1] != s.context_dim:
            raise ValueError(
                f"context_tokens have width {context.shape[-1]}, this policy was built for "
                f"{s.context_dim}: use the Stage II encoders it was trained with"
            )
        if context_mask is not None and context_mask.shape != context.shape[:2]:
            raise ValueError(
                f"context_mask {tuple(context_mask.shape)} does not match context_tokens "
                f"{tuple(context.shape)}"
            )
        if self.uses_motifs:
            if motif is None:
                raise ValueError(
                    "this policy is motif-conditioned but no motif tokens (motif_z_q) were given"
                )
            if motif.shape[1:] != (s.num_motifs, s.motif_dim):
                raise ValueError(
                    f"motif tokens have shape {tuple(motif.shape)}, this policy expects (B, "
                    f"{s.num_motifs}, {s.motif_dim}): the tokenizer differs from the one it was "
                    "trained with"
                )
        self.projectors.check_robots(robot_id)

    # -- pieces ----------------------------------------------------------------------------------
    def prepare(self, proprio, robot_id, motif, context, context_mask):
        """Per-chunk work: prefix tokens (B, S [+ M], D) and the context key/value cache."""
        self._check(proprio, robot_id, motif, context, context_mask)
        prefix = [self.projectors.encode_state(proprio, robot_id) + self.type_embedding[STATE]]
        if self.uses_motifs:
            prefix.append(
                self.motif_encoder(motif) + self.type_embedding[MOTIF] + self.motif_position
            )
        cache = self.dit.context_cache(self.context_proj(context))
        return torch.cat(prefix, dim=1), cache, context_mask, robot_id

    def velocity(self, x_tau: torch.Tensor, tau: torch.Tensor, prepared) -> torch.Tensor:
        prefix, cache, context_mask, robot_id = prepared
        s = self.shapes
        if x_tau.shape[1:] != (s.action_horizon, s.action_dim_max):
            raise ValueError(
                f"action chunk has shape {tuple(x_tau.shape)}, this policy expects (B, "
                f"{s.action_horizon}, {s.action_dim_max}) (H_a x A_max, zero-padded)"
            )
        actions = (
            self.projectors.encode_actions(x_tau, robot_id)
            + self.type_embedding[ACTION]
            + self.action_position
        )
        h = self.dit(
            torch.cat([prefix, actions], dim=1), self.time_embedding(tau), cache, context_mask
        )
        return self.projectors.decode_actions(h[:, -s.action_horizon :], robot_id, s.action_dim_max)

    def forward(
        self, x_tau, tau, proprio, robot_id, motif, context, context_mask=None
    ) -> torch.Tensor:
        return self.velocity(
            x_tau, tau, self.prepare(proprio, robot_id, motif, context, context_mask)
        )

    @torch.no_grad()
    def sample(
        self,
        flow: FlowMatching,
        proprio,
        robot_id,
        motif,
        context,
        context_mask=None,
        noise: torch.Tensor | None = None,
        action_dim_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """An action chunk (B, H_a, A_max) in normalised units, integrated from ``noise``
        (default N(0, I))."""
        s = self.shapes
        B = proprio.shape[0]
        prepared = self.prepare(proprio, robot_id, motif, context, context_mask)
        x0 = (
            noise
            if noise is not None
            else torch.randn(
                B, s.action_horizon, s.action_dim_max, device=proprio.device, dtype=proprio.dtype
            )
        )
        if action_dim_mask is not None:
            x0 = x0 * action_dim_mask[:, None, :].to(x0.dtype)
        return flow.integrate(lambda x, t: self.velocity(x, t, prepared), x0)

    # -- deployment fast path --------------------------------------------------------------------
    def _time_conditioning_params(self) -> list[torch.Tensor]:
        """The parameters the per-step adaLN terms depend on (time embedding MLP, every ada
        Linear)."""
        ada = [blk.ada[1] for blk in self.dit.blocks] + [self.dit.ada_out[1]]
        return [*self.time_embedding.parameters(), *(p for m in ada for p in (m.weight, m.bias))]

    def _step_modulation(self, flow: FlowMatching, dtype: torch.dtype, device) -> list:
        """``DiT.time_modulation`` of every velocity evaluation of ``flow.integrate``, in call order
        (called under inference mode by :meth:`sample_fast`).

        The flow times are recorded from a dry run of ``flow.integrate`` itself (so they are
        exactly the tensors the integrator builds; fixed-step integrators only, whose times do
        not depend on x). Cached until the time-conditioning weights change (version counters,
        storage)."""
        params = self._time_conditioning_params()
        key = (flow.steps, flow.integrator, flow.num_buckets, dtype, str(device))
        if any(torch.is_inference(p) for p in params):
            versions = None  # inference-mode weights track no versions: recompute every chunk
        else:
            versions = tuple((id(p), p._version, p.data_ptr()) for p in params)
        cached = _STEP_MODULATION.get(self)
        if (
            versions is not None
            and cached is not None
            and cached[0] == key
            and cached[1] == versions
        ):
            return cached[2]
        taus: list[torch.Tensor] = []
        flow.integrate(
            lambda x, t: (taus.append(t), torch.zeros_like(x))[1],
            torch.zeros(1, 1, dtype=dtype, device=device),
        )
        steps = self.dit.time_modulation(self.time_embedding(torch.cat(taus)))
        if versions is not None:
            _STEP_MODULATION[self] = (key, versions, steps)
        return steps

    @torch.no_grad()
    def sample_fast(
        self,
        flow: FlowMatching,
        proprio,
        robot_id,
        motif,
        context,
        context_mask=None,
        noise: torch.Tensor | None = None,
        action_dim_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """:meth:`sample` for deployment (same arguments, same chunk (B, H_a, A_max) up to float
        rounding).

        Every sample of the batch shares the flow time (as in :meth:`sample`). Runs under
        ``torch.inference_mode`` and returns an ordinary tensor (a clone), so callers may still
        modify it in place. In train mode (dropout active) this is :meth:`sample`."""
        if self.training:
            return self.sample(
                flow, proprio, robot_id, motif, context, context_mask, noise, action_dim_mask
            )
        with torch.inference_mode():
            chunk = self._sample_fast(
                flow, proprio, robot_id, motif, context, context_mask, noise, action_dim_mask
            )
        return chunk.clone()

    def _sample_fast(
        self, flow, proprio, robot_id, motif, context, context_mask, noise, action_dim_mask
    ) -> torch.Tensor:
        s = self.shapes
        B, H = proprio.shape[0], s.action_horizon
        prefix, cache, context_mask, robot_id = self.prepare(
            proprio, robot_id, motif, context, context_mask
        )
        x0 = (
            noise
            if noise is not None
            else torch.randn(B, H, s.action_dim_max, device=proprio.device, dtype=proprio.dtype)
        )
        if x0.shape != (B, H, s.action_dim_max):
            raise ValueError(
                f"noise has shape {tuple(x0.shape)}, this policy expects ({B}, {H}, "
                f"{s.action_dim_max}) (B x H_a x A_max)"
            )
        if action_dim_mask is not None:
            x0 = x0 * action_dim_mask[:, None, :].to(x0.dtype)
        attn_mask, context_any = self.dit.inference_masks(context_mask, x0.dtype)
        steps = iter(self._step_modulation(flow, x0.dtype, x0.device))
        action_bias = self.type_embedding[ACTION] + self.action_position  # (H_a, D), once per chunk
        encode, decode = self._fast_projectors(robot_id)

        def velocity(x_tau, tau):
            step = next(steps, None)
            if step is None:
                raise RuntimeError(
                    "flow.integrate evaluated the velocity more often than its dry run did: "
                    "sample_fast needs a fixed-step integrator"
                )
            h = self.dit.infer(
                torch.cat([prefix, encode(x_tau) + action_bias], dim=1),
                step,
                cache,
                attn_mask,
                context_any,
                n_out=H,
            )
            return decode(h)

        return flow.integrate(velocity, x0)

    def _fast_projectors(self, robot_id: torch.Tensor):
        """(encode x_tau (B, H_a, A_max) -> (B, H_a, D), decode (B, H_a, D) -> (B, H_a, A_max)):
        for a one-robot batch (the deployed actor) that robot's MLPs directly,
        else the routing ``EmbodimentProjectors`` methods."""
        rid = robot_id.reshape(-1)
        a_max = self.shapes.action_dim_max
        if rid.numel() == 0 or not bool((rid == rid[0]).all()):
            return (lambda x: self.projectors.encode_actions(x, robot_id)), (
                lambda h: self.projectors.decode_actions(h, robot_id, a_max)
            )
        name = list_embodiments()[int(rid[0])]  # a known robot: prepare() checked
        a = get_embodiment(name).action_dim
        enc, dec = self.projectors.action_encoders[name], self.projectors.action_decoders[name]
        return (lambda x: _run_fast(enc, x[..., :a])), (
            lambda h: F.pad(_run_fast(dec, h), (0, a_max - a))
        )


def _run_fast(seq: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """A Sequential (torchrl ``MLP``) with its Linear layers called functionally (no module-call
    overhead)."""
    for layer in seq:
        x = F.linear(x, layer.weight, layer.bias) if isinstance(layer, nn.Linear) else layer(x)
    return x
