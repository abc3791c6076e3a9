"""The frozen part of Stage III: context tokens and motif tokens for the flow policy.

    motif="predicted"    (Algorithm 1)  obs --context--> CONTEXT_TOKENS/MASK --R_xi--> MOTIF_PRED
                                            --codebook--> MOTIF_Z_Q
    motif="ground_truth" (upper bound)  obs --context--> CONTEXT_TOKENS/MASK
                                        POSE_WINDOW (future, from t) --Stage I encoder--> MOTIF_Z_E
                                            --codebook--> MOTIF_Z_Q
    motif="none"         (w/o motif)    obs --context--> CONTEXT_TOKENS/MASK

All of it comes from the Stage II checkpoint (context encoders + predictor) and the Stage I
tokenizer it was trained against, stays in eval mode and runs without gradients. The
codebook fingerprint (sha256 of the codebook weights) ties a policy to its tokenizer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn

from motif_rl import keys


def codebook_fingerprint(tokenizer) -> str:
    """sha256 of the tokenizer's codebook weights (its identity as far as Stage III is
    concerned)."""
    from motif_rl.encoders.frozen import state_sha256

    return state_sha256(tokenizer.quantizer.codebook)


@dataclass
class Conditioning:
    """Frozen Stage I/II modules + where they came from."""

    # motif_rl.encoders.ContextEncoder: obs keys -> (CONTEXT_TOKENS, CONTEXT_MASK)
    context: nn.Module
    # motif_rl.predictor.model.MotifPredictor (None = not needed / not given)
    predictor: nn.Module | None
    # motif_rl.tokenizer.MotifTokenizer (codebook, and encoder for ground_truth)
    tokenizer: nn.Module | None
    # provenance: predictor checkpoint path, fingerprints
    source: dict = field(default_factory=dict)

    def __post_init__(self):
        for m in (self.context, self.predictor, self.tokenizer):
            if m is not None:
                m.eval()
                for p in m.parameters():
                    p.requires_grad_(False)

    @property
    def context_dim(self) -> int:
        return int(self.context.context_dim)

    @property
    def motif_shape(self) -> tuple[int, int]:
        """(M, d_e) of the tokenizer's motif tokens."""
        if self.tokenizer is None:
            raise ValueError("no tokenizer: motif-conditioned policies need the Stage I tokenizer")
        return int(self.tokenizer.num_tokens), int(self.tokenizer.cfg.latent_dim)

    def fingerprint(self) -> dict:
        """What a policy checkpoint records to refuse another tokenizer / predictor later."""
        out = dict(self.source)
        from motif_rl.encoders.frozen import state_sha256

        out["context_dim"] = self.context_dim
        out["context_sha256"] = state_sha256(self.context.checkpoint_state())
        if self.predictor is not None:
            out["predictor_sha256"] = state_sha256(self.predictor)
        if self.tokenizer is not None:
            out["codebook_sha256"] = codebook_fingerprint(self.tokenizer)
        return out

    def module(self, motif: str) -> TensorDictSequential:
        """TensorDictSequential writing CONTEXT_TOKENS, CONTEXT_MASK (+ MOTIF_Z_Q unless
        motif="none")."""
        from motif_rl.encoders.context import make_context_module
        from motif_rl.tokenizer.modules import make_codebook_module, make_encoder_module

        parts: list[TensorDictModule] = [make_context_module(self.context)]
        if motif == "predicted":
            if self.predictor is None or self.tokenizer is None:
                raise ValueError(
                    "policy.motif=predicted needs the Stage II predictor and the Stage I tokenizer "
                    "(give --predictor CKPT)"
                )
            from motif_rl.predictor.modules import make_predictor_module

            parts += [
                make_predictor_module(self.predictor),
                make_codebook_module(self.tokenizer, in_key=keys.MOTIF_PRED),
            ]
        elif motif == "ground_truth":
            if self.tokenizer is None:
                raise ValueError("policy.motif=ground_truth needs the Stage I tokenizer")
            parts += [
                make_encoder_module(self.tokenizer),
                make_codebook_module(self.tokenizer, in_key=keys.MOTIF_Z_E),
            ]
        elif motif != "none":
            raise ValueError(f"unknown motif mode {motif!r}: 'predicted', 'none' or 'ground_truth'")
        return TensorDictSequential(*parts)

    def to(self, device) -> Conditioning:
        for m in (self.context, self.predictor, self.tokenizer):
            if m is not None:
                m.to(device)
        return self


def load_conditioning(predictor_checkpoint: str | Path) -> Conditioning:
    """Rebuild the frozen Stage II context encoders + predictor and their Stage I tokenizer from a
    Stage II checkpoint (``motif-rl train predictor``'s output)."""
    try:
        from motif_rl.predictor.pretrained import load_predictor
    except ImportError as err:
        raise RuntimeError(
            f"cannot load the Stage II checkpoint {predictor_checkpoint}: "
            f"motif_rl.predictor.pretrained.load_predictor is not available ({err})"
        ) from None
    context, predictor, tokenizer, ckpt = load_predictor(predictor_checkpoint)
    return Conditioning(
        context=context,
        predictor=predictor,
        tokenizer=tokenizer,
        source={"predictor_checkpoint": str(Path(ckpt.path).resolve())},
    )


@torch.no_grad()
def condition(module: TensorDictSequential, batch):
    """Run the frozen conditioning on ``batch`` (in place) without gradients."""
    return module(batch)
