"""Context encoders for Stage II/III behind one interface: observation + instruction ->
context tokens.

- ``state``: task state (object/goal poses) -> one token per entity (trained; the CPU default);
- ``vision``: DINOv2 (frozen, ``transformers``) or a small CNN (trained); base + wrist cameras;
- ``language``: fixed / all-MiniLM-L6-v2 / T5 instruction embeddings, encoded once and cached;
- ``context``: ``ContextEncoder`` (projection + concat) and its ``TensorDictModule``
  (-> CONTEXT_TOKENS, CONTEXT_MASK); ``factory.build_context_encoder(cfg)`` and
  ``factory.check_encoder_weights(cfg)`` (the pre-flight of the pretrained weights);
- ``frozen``: ``FrozenBackbone``, weight fingerprints, weight-location errors.

See docs/predictor.md.
"""

from motif_rl.encoders.context import ContextEncoder, ContextModule, make_context_module
from motif_rl.encoders.factory import build_context_encoder, check_encoder_weights
from motif_rl.encoders.frozen import FrozenBackbone, WeightsFolderError, state_sha256
from motif_rl.encoders.language import InstructionEncoder, instruction_texts
from motif_rl.encoders.state import TaskStateEncoder
from motif_rl.encoders.vision import Dinov2ImageEncoder, MultiCameraEncoder, SmallCNNImageEncoder

__all__ = [
    "ContextEncoder",
    "ContextModule",
    "Dinov2ImageEncoder",
    "FrozenBackbone",
    "InstructionEncoder",
    "MultiCameraEncoder",
    "SmallCNNImageEncoder",
    "TaskStateEncoder",
    "WeightsFolderError",
    "build_context_encoder",
    "check_encoder_weights",
    "instruction_texts",
    "make_context_module",
    "state_sha256",
]
