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


# A save_pretrained folder (what `huggingface-cli download ID --local-dir DIR` writes) holds
# config.json and the weights: one file, or an index naming its shards.
WEIGHT_FILES = ("model.safetensors", "pytorch_model.bin")
WEIGHT_INDEXES = ("model.safetensors.index.json", "pytorch_model.bin.index.json")
TOKENIZER_FILES = ("tokenizer.json", "spiece.model", "tokenizer_config.json")


class WeightsFolderError(FileNotFoundError):
    """Pretrained weights that cannot be found or read; the message says how to get them."""


def weights_fix(hub_id: str, field: str, cpu_alternative: str) -> str:
    """How to get a pretrained folder onto an offline machine (the end of every weights error)."""
    name = hub_id.split("/")[-1]
    return (
        f"Get the whole folder on a machine with network access, e.g.\n"
        f"    hf download {hub_id} --local-dir /path/to/{name}\n"
        f"(huggingface_hub < 1.0: huggingface-cli download {hub_id} --local-dir /path/to/{name}; "
        f'or python -c "from transformers import AutoModel; '
        f"AutoModel.from_pretrained('{hub_id}').save_pretrained('/path/to/{name}')\"),\n"
        f"copy the folder here and set {field}=/path/to/{name} (docs/vision.md); "
        f"or use {cpu_alternative}"
    )


def missing_weights_message(
    what: str, source: str, hub_id: str, field: str, cpu_alternative: str
) -> str:
    """The error text for weights that cannot be found (says how to get them)."""
    return f"{what} weights not found at {source!r}. " + weights_fix(hub_id, field, cpu_alternative)


def folder_problems(folder: Path, model_type: str, tokenizer: bool = False) -> list[str]:
    """What a local ``save_pretrained`` folder lacks (or has wrong); [] when it looks complete.

    Checks config.json (present, JSON, ``model_type``), the weights (a non-empty
    model.safetensors / pytorch_model.bin, or an index whose shards are all there) and, with
    ``tokenizer``, a tokenizer file. Reads no weights.
    """
    import json

    problems = []
    config = folder / "config.json"
    if not config.is_file():
        problems.append("config.json")
    else:
        try:
            found = json.loads(config.read_text()).get("model_type")
        except (OSError, ValueError, AttributeError) as err:
            problems.append(f"a readable config.json (it cannot be parsed: {err})")
        else:
            if found is not None and found != model_type:
                problems.append(
                    f"a {model_type} config.json (it describes a {found!r} model: another "
                    "model's folder?)"
                )
    weights = [folder / f for f in WEIGHT_FILES if (folder / f).is_file()]
    indexes = [folder / f for f in WEIGHT_INDEXES if (folder / f).is_file()]
    if weights and all(w.stat().st_size == 0 for w in weights):
        problems.append(f"non-empty weights ({weights[0].name} is 0 bytes: an interrupted copy?)")
    elif not weights and indexes:
        try:
            shards = sorted(set(json.loads(indexes[0].read_text())["weight_map"].values()))
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
            problems.append(f"a readable {indexes[0].name} ({err})")
        else:
            lost = [s for s in shards if not (folder / s).is_file()]
            if lost:
                problems.append(
                    f"{len(lost)} of the {len(shards)} weight shards {indexes[0].name} names "
                    f"({', '.join(lost[:3])}{', ...' if len(lost) > 3 else ''})"
                )
    elif not weights:
        problems.append(f"the weights ({' or '.join(WEIGHT_FILES)})")
    if tokenizer and not any((folder / f).is_file() for f in TOKENIZER_FILES):
        problems.append(f"the tokenizer ({' or '.join(TOKENIZER_FILES[:2])})")
    return problems


def check_local_weights(
    folder: str | Path,
    what: str,
    hub_id: str,
    field: str,
    cpu_alternative: str,
    model_type: str,
    tokenizer: bool = False,
) -> None:
    """Raise :class:`WeightsFolderError` naming ``folder``, what it lacks and how to get it."""
    folder = Path(folder)
    fix = weights_fix(hub_id, field, cpu_alternative)
    if not folder.exists():
        raise WeightsFolderError(f"{what} weights folder {folder} does not exist. {fix}")
    if not folder.is_dir():
        raise WeightsFolderError(
            f"{what} weights: {folder} is a file; {field} names the folder holding config.json "
            f"and the weights. {fix}"
        )
    problems = folder_problems(folder, model_type, tokenizer)
    if not problems:
        return
    held = sorted(p.name for p in folder.iterdir())
    shown = ", ".join(held[:8]) + (", ..." if len(held) > 8 else "") if held else "nothing"
    cache = sorted((folder / "snapshots").glob("*")) if (folder / "snapshots").is_dir() else []
    hint = (
        f" It looks like a Hugging Face cache folder: point {field} at {cache[0]} instead."
        if cache
        else ""
    )
    raise WeightsFolderError(
        f"{what} weights folder {folder} is incomplete: it lacks {'; '.join(problems)} "
        f"(it holds: {shown}).{hint} {fix}"
    )


def unreadable_weights_error(what: str, source: str, err: BaseException, fix: str):
    """The error for weights transformers found but could not read (a truncated copy)."""
    first = (str(err).splitlines() or [type(err).__name__])[0]
    return WeightsFolderError(
        f"{what} weights at {source!r} cannot be read ({type(err).__name__}: {first}): a "
        f"partial or corrupted copy? {fix}"
    )
