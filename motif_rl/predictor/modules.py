"""TensorDict wrappers of Stage II (in/out keys from ``motif_rl.keys``).

- ``make_predictor_module``: CONTEXT_TOKENS, CONTEXT_MASK -> MOTIF_PRED;
- ``make_motif_inference``: the deployed chain for Stage III::

      obs keys --context--> CONTEXT_TOKENS, CONTEXT_MASK --R_xi--> MOTIF_PRED
               --codebook (Stage I, frozen)--> MOTIF_Z_Q (quantised z~_q), MOTIF_CODES
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule, TensorDictSequential

from motif_rl import keys
from motif_rl.encoders.context import ContextEncoder, make_context_module
from motif_rl.predictor.model import MotifPredictor


def make_predictor_module(predictor: MotifPredictor) -> TensorDictModule:
    """CONTEXT_TOKENS (B, N_c, D_c), CONTEXT_MASK (B, N_c) -> MOTIF_PRED (B, M, d_e)."""
    return TensorDictModule(
        predictor, in_keys=[keys.CONTEXT_TOKENS, keys.CONTEXT_MASK], out_keys=[keys.MOTIF_PRED]
    )


def make_motif_inference(
    context: ContextEncoder, predictor: MotifPredictor, tokenizer
) -> TensorDictSequential:
    """Observation -> context -> z-hat -> nearest Stage I codebook entries (MOTIF_Z_Q,
    MOTIF_CODES)."""
    from motif_rl.tokenizer.modules import make_codebook_module

    return TensorDictSequential(
        make_context_module(context),
        make_predictor_module(predictor),
        make_codebook_module(tokenizer, in_key=keys.MOTIF_PRED),
    )
