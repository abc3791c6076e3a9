"""Stage I: the action-motif tokenizer (VQ-VAE + progress-aware alignment + embodiment adversary).

- ``model``: pure ``nn.Module``s (``MotifEncoder``, ``MotifDecoder``, ``MotifTokenizer``);
- ``discriminator``: ``EmbodimentDiscriminator`` behind a gradient-reversal layer;
- ``modules``: their ``TensorDictModule`` wrappers (in/out keys from ``motif_rl.keys``);
- ``loss``: ``MotifTokenizerLoss`` returning a TensorDict of ``loss_*`` terms;
- ``pretrained``: ``load_tokenizer``, a trained tokenizer from a checkpoint directory;
- ``analysis``: held-out metrics behind ``motif-rl analyze tokenizer``.
"""

_LAZY = {
    "MotifTokenizer": "motif_rl.tokenizer.model",
    "MotifEncoder": "motif_rl.tokenizer.model",
    "MotifDecoder": "motif_rl.tokenizer.model",
    "EmbodimentDiscriminator": "motif_rl.tokenizer.discriminator",
    "MotifTokenizerLoss": "motif_rl.tokenizer.loss",
    "make_tokenizer_module": "motif_rl.tokenizer.modules",
    "make_encoder_module": "motif_rl.tokenizer.modules",
    "make_codebook_module": "motif_rl.tokenizer.modules",
}


def __getattr__(name):  # PEP 562: `import motif_rl.tokenizer` alone does not import torch
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'motif_rl.tokenizer' has no attribute {name!r}")


__all__ = sorted(_LAZY)
