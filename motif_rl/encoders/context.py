"""The one interface: observation + language encoders -> CONTEXT_TOKENS, CONTEXT_MASK.

    "state"    : TASK_STATE, TASK_STATE_MASK   -> (B, E, D_s)   --Linear--> (B, E, D_c)   + type emb
    "vision"   : RGB_BASE, RGB_WRIST           -> (B, C*P, D_v) --Linear--> (B, C*P, D_c) + type emb
    "language" : INSTRUCTION_ID                -> (B, L, D_l)   --Linear--> (B, L, D_c)   + type emb
    concat along tokens -> CONTEXT_TOKENS (B, N_c, D_c), CONTEXT_MASK (B, N_c)

Each part is an ``nn.Module`` with ``in_keys``, ``out_dim``, ``frozen`` and ``identity()``,
whose ``forward(*inputs)`` returns (tokens (B, N, D), mask (B, N)). The projections and type
embeddings are trained with the perceiver (widths differ per encoder); the pretrained
backbones inside the parts stay frozen. Stage III cross-attends to exactly these tokens.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn

from motif_rl import keys
from motif_rl.encoders.frozen import BACKBONE_ATTR

PART_ORDER = ("state", "vision", "language")


class ContextEncoder(nn.Module):
    """``forward(*inputs in self.in_keys order) -> (tokens (B, N_c, D_c), mask (B, N_c))``."""

    def __init__(self, parts: dict[str, nn.Module], context_dim: int):
        super().__init__()
        if not parts:
            raise ValueError("the context needs at least one encoder (state, vision or language)")
        names = [n for n in PART_ORDER if n in parts] + [n for n in parts if n not in PART_ORDER]
        self.parts = nn.ModuleDict({n: parts[n] for n in names})
        self.proj = nn.ModuleDict({n: nn.Linear(parts[n].out_dim, context_dim) for n in names})
        self.type_embedding = nn.Parameter(torch.randn(len(names), context_dim) * 0.02)
        self.context_dim = context_dim
        self.in_keys: list[str] = list(dict.fromkeys(k for n in names for k in parts[n].in_keys))

    def forward(self, *inputs: torch.Tensor):
        by_key = dict(zip(self.in_keys, inputs))
        tokens, masks = [], []
        for i, (name, part) in enumerate(self.parts.items()):
            t, m = part(*(by_key[k] for k in part.in_keys))
            tokens.append(self.proj[name](t) + self.type_embedding[i])
            masks.append(m.to(t.device))
        return torch.cat(tokens, dim=1), torch.cat(masks, dim=1)  # (B, N_c, D_c), (B, N_c)

    # -- checkpoints: trained weights + cached language table; frozen backbones are re-loaded ----
    def checkpoint_state(self) -> dict[str, torch.Tensor]:
        """State dict without the weights of frozen pretrained backbones (recorded by hash
        instead)."""
        return {k: v for k, v in self.state_dict().items() if f".{BACKBONE_ATTR}." not in f".{k}"}

    def load_checkpoint_state(self, state: dict[str, torch.Tensor], where: str = "") -> None:
        from motif_rl.checkpoint import CheckpointError

        own = self.checkpoint_state()
        missing, unexpected = sorted(set(own) - set(state)), sorted(set(state) - set(own))
        shapes = [
            f"{k}: {tuple(state[k].shape)} in checkpoint, {tuple(own[k].shape)} here"
            for k in own
            if k in state and state[k].shape != own[k].shape
        ]
        if missing or unexpected or shapes:
            raise CheckpointError(
                f"the context-encoder weights in {where} do not fit the encoders built from its "
                f"config: missing {missing[:6]}, unexpected {unexpected[:6]} {shapes[:6]}"
            )
        self.load_state_dict(state, strict=False)

    def identity(self) -> dict:
        """Which encoders this context uses and their weights' identity (for the checkpoint
        manifest)."""
        return {
            "context_dim": self.context_dim,
            "parts": {n: p.identity() for n, p in self.parts.items()},
            "frozen": [n for n, p in self.parts.items() if p.frozen],
        }


class ContextModule(TensorDictModule):
    """``TensorDictModule`` around a :class:`ContextEncoder` that names missing inputs clearly."""

    def __init__(self, encoder: ContextEncoder):
        super().__init__(
            encoder,
            in_keys=list(encoder.in_keys),
            out_keys=[keys.CONTEXT_TOKENS, keys.CONTEXT_MASK],
        )

    def forward(self, tensordict: TensorDictBase, *args, **kwargs):
        missing = [k for k in self.in_keys if k not in tensordict.keys()]
        if missing:
            hint = ""
            if any(k in (keys.RGB_BASE, keys.RGB_WRIST) for k in missing):
                hint = (
                    " The recipe's vision encoder needs camera images. Training on a state-only "
                    "dataset: render it, `motif-rl demos render DATASET --out DATASET-rgb`, "
                    "then set data.dataset_dir=DATASET-rgb (`motif-rl run --recipe` renders the "
                    "episodes its split uses by itself). Evaluating: add --obs rgb. Or use the "
                    "state observation: predictor.encoders.vision=none "
                    "predictor.encoders.state=true."
                )
            raise KeyError(
                f"the context encoders need {missing}, which the batch lacks "
                f"(it has {sorted(map(str, tensordict.keys()))}).{hint}"
            )
        return super().forward(tensordict, *args, **kwargs)


def make_context_module(encoder: ContextEncoder) -> ContextModule:
    """Observation + instruction keys -> CONTEXT_TOKENS (B, N_c, D_c), CONTEXT_MASK (B, N_c)."""
    return ContextModule(encoder)
