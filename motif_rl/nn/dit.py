"""Diffusion Transformer (DiT) trunk with adaLN conditioning and cross-attention to a context.

One block (Peebles & Xie's adaLN-Zero, plus a cross-attention sub-layer)::

    x (B, N, D), cond (B, D), context (B, N_c, D) + mask (B, N_c)
    shift/scale/gate (9 x (B, D)) = Linear(SiLU(cond))    zero-initialised: block = identity at init
    x = x + gate1 * SelfAttn(LN(x) * (1 + scale1) + shift1)
    x = x + gate2 * CrossAttn(q=LN(x) * (1 + scale2) + shift2, kv=context, key mask)
    x = x + gate3 * MLP(LN(x) * (1 + scale3) + shift3)
    out = Linear(LN(x) * (1 + scale) + shift)             final adaLN layer

Attention is written here (not ``nn.MultiheadAttention``) so that the context's key/value
projections can be computed once per action chunk and reused by every integration step
(:meth:`DiT.context_cache`), which is most of the CPU cost of a cross-attention layer.

Inference fast path (``DiT.time_modulation`` + ``DiT.infer``; no autograd, eval semantics,
the same parameters; ``forward`` is untouched and is what training runs)::

    flow times of one chunk (S,) --time embedding--> cond (S, D) --every ada Linear, once-->
        per step s, per block: shift/(1 + scale)/gate (9, D)  cached by the policy across chunks
    block: layer_norm(x, weight=1 + scale, bias=shift) -> attention/MLP -> addcmul(x, gate, .)
    last block: queries, cross-attention and MLP for the last ``n_out`` tokens only (the
        action tokens the decoder reads; keys/values still see every token)
    modules called through their functional form (no nn.Module call overhead, no hooks)
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

_SQRT_2_OVER_PI = math.sqrt(2.0 / math.pi)


def _linear(layer: nn.Linear, x: torch.Tensor) -> torch.Tensor:
    return F.linear(x, layer.weight, layer.bias)


def gelu_tanh_(x: torch.Tensor) -> torch.Tensor:
    """In place, ``F.gelu(x, approximate="tanh")`` written as
    x * sigmoid(2 sqrt(2/pi) (x + 0.044715 x^3)) (0.5 (1 + tanh z) = sigmoid(2z)): equal up to
    float rounding, ~1.3x faster than torch's kernel on this CPU."""
    u = x * x
    u.mul_(0.044715 * 2 * _SQRT_2_OVER_PI).add_(2 * _SQRT_2_OVER_PI).mul_(x).sigmoid_()
    return x.mul_(u)


def _modulate(x: torch.Tensor, shift: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    return x * (1 + scale[:, None]) + shift[:, None]


def _key_mask(mask: torch.Tensor | None, n_q: int) -> torch.Tensor | None:
    """(B, N_c) True = real -> (B, 1, N_q, N_c) bool attention mask; all-padding rows attend to all
    (their output is zeroed afterwards by the caller) so softmax never sees an empty row."""
    if mask is None:
        return None
    mask = mask.bool() | ~mask.bool().any(-1, keepdim=True)
    return mask[:, None, None, :].expand(-1, 1, n_q, -1)


class Attention(nn.Module):
    """Multi-head attention: ``forward(x (B, N, D), kv (k, v) or None) -> (B, N, D)``."""

    def __init__(self, dim: int, num_heads: int, dropout: float = 0.0, cross: bool = False):
        super().__init__()
        if dim % num_heads:
            raise ValueError(f"hidden size {dim} must be divisible by num_heads={num_heads}")
        self.num_heads, self.cross, self.dropout = num_heads, cross, dropout
        self.q = nn.Linear(dim, dim)
        self.kv = nn.Linear(dim, 2 * dim)
        self.out = nn.Linear(dim, dim)

    def _heads(self, x: torch.Tensor) -> torch.Tensor:  # (B, N, D) -> (B, h, N, D/h)
        B, N, D = x.shape
        return x.view(B, N, self.num_heads, D // self.num_heads).transpose(1, 2)

    def keys_values(self, source: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        k, v = self.kv(source).chunk(2, dim=-1)
        return self._heads(k), self._heads(v)

    def forward(
        self,
        x: torch.Tensor,
        kv: tuple[torch.Tensor, torch.Tensor] | None = None,
        mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        q = self._heads(self.q(x))
        k, v = kv if kv is not None else self.keys_values(x)
        h = F.scaled_dot_product_attention(
            q, k, v, attn_mask=mask, dropout_p=self.dropout if self.training else 0.0
        )
        B, _, N, _ = h.shape
        return self.out(h.transpose(1, 2).reshape(B, N, -1))

    # -- inference fast path ---------------------------------------------------------------------
    def infer_keys_values(self, source: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`keys_values` (inference)."""
        k, v = _linear(self.kv, source).chunk(2, dim=-1)
        return self._heads(k), self._heads(v)

    def infer(
        self,
        x: torch.Tensor,
        kv: tuple[torch.Tensor, torch.Tensor],
        mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """:meth:`forward` without dropout: queries ``x`` (B, N_q, D), ``kv`` from
        :meth:`infer_keys_values` or the context cache."""
        h = F.scaled_dot_product_attention(self._heads(_linear(self.q, x)), *kv, attn_mask=mask)
        B, _, N, _ = h.shape
        return _linear(self.out, h.transpose(1, 2).reshape(B, N, -1))


class DiTBlock(nn.Module):
    """adaLN-Zero block: self-attention, cross-attention to the context, MLP (see module doc)."""

    def __init__(self, dim: int, num_heads: int, mlp_ratio: float = 4.0, dropout: float = 0.0):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.self_attn = Attention(dim, num_heads, dropout)
        self.norm2 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.cross_attn = Attention(dim, num_heads, dropout, cross=True)
        self.norm3 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        hidden = int(dim * mlp_ratio)
        self.mlp = nn.Sequential(
            nn.Linear(dim, hidden),
            nn.GELU(approximate="tanh"),
            nn.Dropout(dropout),
            nn.Linear(hidden, dim),
            nn.Dropout(dropout),
        )
        self.ada = nn.Sequential(nn.SiLU(), nn.Linear(dim, 9 * dim))
        nn.init.zeros_(self.ada[1].weight)
        nn.init.zeros_(self.ada[1].bias)

    def forward(
        self,
        x: torch.Tensor,
        cond: torch.Tensor,
        context_kv: tuple[torch.Tensor, torch.Tensor],
        context_mask: torch.Tensor | None,
        context_any: torch.Tensor | None,
    ) -> torch.Tensor:
        s1, c1, g1, s2, c2, g2, s3, c3, g3 = self.ada(cond).chunk(9, dim=-1)
        x = x + g1[:, None] * self.self_attn(_modulate(self.norm1(x), s1, c1))
        cross = self.cross_attn(_modulate(self.norm2(x), s2, c2), kv=context_kv, mask=context_mask)
        if context_any is not None:
            cross = (
                cross * context_any[:, None, None]
            )  # samples without any real context token get none
        x = x + g2[:, None] * cross
        return x + g3[:, None] * self.mlp(_modulate(self.norm3(x), s3, c3))

    def infer(
        self,
        x: torch.Tensor,
        mod: tuple[torch.Tensor, ...],
        context_kv: tuple[torch.Tensor, torch.Tensor],
        context_mask: torch.Tensor | None,
        context_any: torch.Tensor | None,
        n_out: int | None = None,
    ) -> torch.Tensor:
        """:meth:`forward` for inference: ``mod`` = this flow step's
        (shift1, 1 + scale1, gate1, ...) 9 x (D,) from :meth:`DiT.time_modulation`; ``n_out``:
        compute only the last ``n_out`` tokens' outputs (B, n_out, D) (their keys/values still
        come from all N tokens)."""
        s1, c1, g1, s2, c2, g2, s3, c3, g3 = mod
        D = (x.shape[-1],)
        h = F.layer_norm(x, D, c1, s1, self.norm1.eps)  # LN(x) * (1 + scale) + shift in one kernel
        kv = self.self_attn.infer_keys_values(h)
        if n_out is not None:
            x, h = x[:, -n_out:], h[:, -n_out:]
        x = torch.addcmul(x, g1, self.self_attn.infer(h, kv))
        cross = self.cross_attn.infer(
            F.layer_norm(x, D, c2, s2, self.norm2.eps), context_kv, context_mask
        )
        if context_any is not None:
            cross = cross * context_any[:, None, None]
        x = torch.addcmul(x, g2, cross)
        fc1, act, fc2 = (
            self.mlp[0],
            self.mlp[1],
            self.mlp[3],
        )  # Linear, GELU(tanh), (Dropout), Linear, (Dropout)
        h = _linear(fc1, F.layer_norm(x, D, c3, s3, self.norm3.eps))
        h = gelu_tanh_(h) if isinstance(act, nn.GELU) and act.approximate == "tanh" else act(h)
        return torch.addcmul(x, g3, _linear(fc2, h))


class DiT(nn.Module):
    """Stack of :class:`DiTBlock` + final adaLN layer.

    ``forward(x (B, N, D), cond (B, D), context (B, N_c, D) | cache, context_mask (B, N_c))
    -> (B, N, D)``.
    The context must already be in the trunk's width ``D`` (the caller projects it).
    """

    def __init__(
        self, dim: int, depth: int, num_heads: int, mlp_ratio: float = 4.0, dropout: float = 0.0
    ):
        super().__init__()
        if depth < 1:
            raise ValueError(f"DiT depth must be >= 1, got {depth}")
        self.blocks = nn.ModuleList(
            DiTBlock(dim, num_heads, mlp_ratio, dropout) for _ in range(depth)
        )
        self.norm_out = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.ada_out = nn.Sequential(nn.SiLU(), nn.Linear(dim, 2 * dim))
        nn.init.zeros_(self.ada_out[1].weight)
        nn.init.zeros_(self.ada_out[1].bias)

    def context_cache(self, context: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Per-block cross-attention keys/values of ``context`` (B, N_c, D): compute once, reuse
        per step."""
        return [blk.cross_attn.keys_values(context) for blk in self.blocks]

    def forward(
        self,
        x: torch.Tensor,
        cond: torch.Tensor,
        context: torch.Tensor | list,
        context_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        cache = context if isinstance(context, list) else self.context_cache(context)
        attn_mask = _key_mask(context_mask, x.shape[1])
        context_any = context_mask.bool().any(-1).to(x.dtype) if context_mask is not None else None
        for blk, kv in zip(self.blocks, cache):
            x = blk(x, cond, kv, attn_mask, context_any)
        shift, scale = self.ada_out(cond).chunk(2, dim=-1)
        return _modulate(self.norm_out(x), shift, scale)

    # -- inference fast path ---------------------------------------------------------------------
    def time_modulation(
        self, cond: torch.Tensor
    ) -> list[tuple[list[tuple[torch.Tensor, ...]], tuple[torch.Tensor, torch.Tensor]]]:
        """cond (S, D), one row per flow step -> per step: (per block its 9 adaLN terms (D,) with
        the scales as 1 + scale, the final layer's (shift, 1 + scale)). One ada Linear per block
        for all S steps; for a batch whose samples share the flow time (sampling)."""
        S, D = cond.shape
        c = F.silu(cond)
        per_block = []
        for blk in self.blocks:
            t = F.linear(c, blk.ada[1].weight, blk.ada[1].bias).view(S, 9, D)
            t[:, 1::3] += 1  # scale1, scale2, scale3 -> 1 + scale
            per_block.append(t)
        out = F.linear(c, self.ada_out[1].weight, self.ada_out[1].bias).view(S, 2, D)
        out[:, 1] += 1
        return [
            ([tuple(t[s].unbind(0)) for t in per_block], (out[s, 0], out[s, 1])) for s in range(S)
        ]

    @staticmethod
    def inference_masks(
        context_mask: torch.Tensor | None, dtype: torch.dtype
    ) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """context_mask (B, N_c) -> (key mask (B, 1, 1, N_c), context_any (B,)) for :meth:`infer`;
        (None, None) when every context token is real (the masks would change nothing)."""
        if context_mask is None:
            return None, None
        mask = context_mask.bool()
        if bool(mask.all()):
            return None, None
        any_ = mask.any(-1)
        return (mask | ~any_[:, None])[:, None, None, :], any_.to(dtype)

    def infer(
        self,
        x: torch.Tensor,
        step: tuple,
        cache: list[tuple[torch.Tensor, torch.Tensor]],
        context_mask: torch.Tensor | None = None,
        context_any: torch.Tensor | None = None,
        n_out: int | None = None,
    ) -> torch.Tensor:
        """:meth:`forward` for inference: x (B, N, D), ``step`` one entry of
        :meth:`time_modulation`, ``cache`` from :meth:`context_cache`, masks from
        :meth:`inference_masks` -> (B, n_out or N, D): with ``n_out`` only the last ``n_out``
        tokens are produced."""
        blocks, (shift, scale) = step
        last = len(self.blocks) - 1
        for i, (blk, kv, mod) in enumerate(zip(self.blocks, cache, blocks)):
            x = blk.infer(x, mod, kv, context_mask, context_any, n_out if i == last else None)
        return F.layer_norm(x, (x.shape[-1],), scale, shift, self.norm_out.eps)
