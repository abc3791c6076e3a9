"""Frozen pretrained backbones and the identity of their weights.

``FrozenBackbone`` holds a pretrained ``nn.Module`` with ``requires_grad=False``, keeps it
in eval mode whatever ``.train()`` its parent receives (no dropout), and runs it under
``torch.no_grad()``. ``state_sha256`` fingerprints a module's weights (for manifests and
for checking that a frozen module stayed unchanged).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import torch
from torch import nn

# Attribute name of a FrozenBackbone inside an encoder (checkpoints skip its weights).
BACKBONE_ATTR = "backbone"


class FrozenBackbone(nn.Module):
    """A pretrained module that never trains: no grads, always eval, forward without autograd."""

    def __init__(self, module: nn.Module):
        super().__init__()
        self.module = module.requires_grad_(False).eval()

    def train(self, mode: bool = True):
        super().train(mode)
        self.module.eval()
        return self

    def forward(self, *args, **kwargs):
        with torch.no_grad():
            return self.module(*args, **kwargs)


def state_sha256(module: nn.Module | dict[str, torch.Tensor]) -> str:
    """sha256 over a module's state dict (names, dtypes, shapes and bytes, in name order)."""
    state = module.state_dict() if isinstance(module, nn.Module) else module
    h = hashlib.sha256()
    for name in sorted(state):
        t = state[name].detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


def weights_source(name_or_path: str) -> tuple[str, bool]:
    """(source, is_local): a local directory, or a Hugging Face hub id like
    ``facebook/dinov2-base``.

    A value that looks like a path (absolute, ``./``, ``~``, or an existing folder) must exist.
    """
    p = Path(name_or_path).expanduser()
    looks_local = (
        p.is_absolute()
        or name_or_path.startswith((".", "~"))
        or p.exists()
        or name_or_path.count("/") > 1
    )
    return (str(p), True) if looks_local else (name_or_path, False)


def missing_weights_message(
    what: str, source: str, hub_id: str, field: str, cpu_alternative: str
) -> str:
    """The error text for weights that cannot be found (says how to get them)."""
    return (
        f"{what} weights not found at {source!r}. Get them on a machine with network access, e.g.\n"
        f"    huggingface-cli download {hub_id} --local-dir /path/to/{hub_id.split('/')[-1]}\n"
        f'(or python -c "from transformers import AutoModel; '
        f"AutoModel.from_pretrained('{hub_id}').save_pretrained('/path/to/dir')\"),\n"
        f"copy the folder here and set {field}=/path/to/dir; or use {cpu_alternative}"
    )
