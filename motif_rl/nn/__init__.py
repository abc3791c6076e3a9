"""Reusable network building blocks (pure ``nn.Module``s, no TensorDict): one concept per file."""

from motif_rl.nn.ema import EMA
from motif_rl.nn.gradient_reversal import GradientReversal, grad_reverse
from motif_rl.nn.local_attention import LocalAttentionTransformer, local_attention_mask
from motif_rl.nn.mlp import make_mlp
from motif_rl.nn.progress_encoding import ProgressPositionalEncoding, sinusoidal_features
from motif_rl.nn.vector_quantizer import VectorQuantizer, codebook_perplexity

__all__ = [
    "EMA",
    "GradientReversal",
    "LocalAttentionTransformer",
    "ProgressPositionalEncoding",
    "VectorQuantizer",
    "codebook_perplexity",
    "grad_reverse",
    "local_attention_mask",
    "make_mlp",
    "sinusoidal_features",
]
