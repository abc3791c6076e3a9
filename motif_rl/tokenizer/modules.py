"""TensorDict wrappers of the Stage I networks (in/out keys from ``motif_rl.keys``).

- ``make_tokenizer_module``: POSE_WINDOW, WINDOW_PROGRESS, WINDOW_MASK
  -> MOTIF_Z_E, MOTIF_Z_Q, MOTIF_CODES, POSE_WINDOW_RECON (training / analysis);
- ``make_encoder_module``: the same inputs -> MOTIF_Z_E (Stage II targets, frozen);
- ``make_codebook_module``: any (M, d_e) token key -> MOTIF_Z_Q, MOTIF_CODES (Stages II/III);
- ``make_discriminator_module``: MOTIF_Z_E -> EMBODIMENT_LOGITS.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from motif_rl import keys
from motif_rl.tokenizer.discriminator import EmbodimentDiscriminator
from motif_rl.tokenizer.model import MotifTokenizer

WINDOW_IN_KEYS = [keys.POSE_WINDOW, keys.WINDOW_PROGRESS, keys.WINDOW_MASK]


class _Encode(nn.Module):
    def __init__(self, tokenizer: MotifTokenizer):
        super().__init__()
        self.tokenizer = tokenizer

    def forward(self, pose_window, progress, mask):
        return self.tokenizer.encode(pose_window, progress, mask)


class _Quantize(nn.Module):
    def __init__(self, tokenizer: MotifTokenizer):
        super().__init__()
        self.tokenizer = tokenizer

    def forward(self, z: torch.Tensor):
        return self.tokenizer.quantizer.quantize(z)


def make_tokenizer_module(tokenizer: MotifTokenizer) -> TensorDictModule:
    """Full VQ-VAE pass on a window batch."""
    return TensorDictModule(
        tokenizer,
        in_keys=WINDOW_IN_KEYS,
        out_keys=[keys.MOTIF_Z_E, keys.MOTIF_Z_Q, keys.MOTIF_CODES, keys.POSE_WINDOW_RECON],
    )


def make_encoder_module(tokenizer: MotifTokenizer) -> TensorDictModule:
    """Encoder only: window batch -> MOTIF_Z_E."""
    return TensorDictModule(_Encode(tokenizer), in_keys=WINDOW_IN_KEYS, out_keys=[keys.MOTIF_Z_E])


def make_codebook_module(
    tokenizer: MotifTokenizer, in_key: str = keys.MOTIF_Z_E
) -> TensorDictModule:
    """Nearest-code lookup (no codebook upkeep): ``in_key`` (M, d_e) -> MOTIF_Z_Q, MOTIF_CODES."""
    return TensorDictModule(
        _Quantize(tokenizer), in_keys=[in_key], out_keys=[keys.MOTIF_Z_Q, keys.MOTIF_CODES]
    )


def make_discriminator_module(discriminator: EmbodimentDiscriminator) -> TensorDictModule:
    """Embodiment logits per token: MOTIF_Z_E -> EMBODIMENT_LOGITS."""
    return TensorDictModule(
        discriminator, in_keys=[keys.MOTIF_Z_E], out_keys=[keys.EMBODIMENT_LOGITS]
    )
