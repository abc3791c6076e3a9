"""Frozen pretrained backbones and the identity of their weights.

``FrozenBackbone`` holds a pretrained ``nn.Module`` with ``requires_grad=False``, keeps it
in eval mode whatever ``.train()`` its parent receives (no dropout), and runs it under
``torch.no_grad()``. ``state_sha256`` fingerprints a module's weights (for manifests and
for checking that a frozen module stayed unchanged).

Where pretrained weights come from (``vision_weights`` / ``language_weights``): a local
``save_pretrained`` folder or a Hugging Face hub id. ``check_weights`` is the cheap pre-flight
(no ``transformers`` import, no network) that every loader and ``motif-rl run`` call first;
``load_pretrained`` loads safetensors only (no pickle) and turns transformers' errors into a
:class:`WeightsFolderError` that says how to get the weights.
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


# A save_pretrained folder (what `hf download ID --local-dir DIR` writes) holds config.json and
# the weights: one safetensors file, or an index naming its shards. Pickled torch weights
# (pytorch_model.bin) are refused: nothing in motif-rl unpickles (motif_rl/checkpoint.py).
WEIGHT_FILES = ("model.safetensors",)
WEIGHT_INDEXES = ("model.safetensors.index.json",)
PICKLE_FILES = ("pytorch_model.bin", "pytorch_model.bin.index.json")
TOKENIZER_FILES = ("tokenizer.json", "spiece.model", "tokenizer_config.json")


class WeightsFolderError(FileNotFoundError, ValueError):
    """Pretrained weights that cannot be found or read; the message says how to get them.

    A ``FileNotFoundError`` (the weights are missing) and a ``ValueError`` (a bad config value):
    every CLI prints it as ``error: ...`` instead of a traceback."""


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


def safetensors_truncation(path: Path) -> str | None:
    """None when ``path``'s size is what its safetensors header announces, else what is wrong.

    The format is an 8-byte little-endian header length, a JSON header whose entries'
    ``data_offsets`` end at the tensor data's length, then the data: a copy cut short (the
    usual interrupted transfer) is found from the header alone, without reading tensors.
    """
    import json
    import struct

    size = path.stat().st_size
    try:
        with path.open("rb") as f:
            (n,) = struct.unpack("<Q", f.read(8))
            if 8 + n > size:
                raise ValueError(f"its header announces {n} bytes")
            header = json.loads(f.read(n))
        end = max(
            (int(v["data_offsets"][1]) for k, v in header.items() if k != "__metadata__"),
            default=0,
        )
    except (OSError, ValueError, KeyError, TypeError, IndexError, struct.error) as err:
        return (
            f"{path.name} ({size} bytes) has no readable safetensors header ({err}): a partial "
            "copy?"
        )
    if 8 + n + end != size:
        return (
            f"{path.name} is {size} bytes, its header announces {8 + n + end}: an interrupted copy?"
        )
    return None


def folder_problems(folder: Path, model_type: str, tokenizer: bool = False) -> list[str]:
    """What a local ``save_pretrained`` folder lacks (or has wrong); [] when it looks complete.

    Checks config.json (present, JSON, ``model_type``), the weights (a non-empty
    model.safetensors, or an index whose shards are all there; pickled pytorch_model.bin alone
    is refused with the one-line conversion) and, with ``tokenizer``, a tokenizer file. Reads no
    weights.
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
    elif weights:
        problems += [f"complete weights ({p})" for p in map(safetensors_truncation, weights) if p]
    elif indexes:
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
            cut = [safetensors_truncation(folder / s) for s in shards if s not in lost]
            problems += [f"complete weight shards ({c})" for c in cut if c]
    elif any((folder / f).is_file() for f in PICKLE_FILES):
        problems.append(
            "safetensors weights (it has pickled pytorch_model.bin weights only, which motif-rl "
            'does not load; convert them once, in place: python -c "from transformers import '
            f"AutoModel; AutoModel.from_pretrained('{folder}').save_pretrained('{folder}')\" "
            "writes model.safetensors)"
        )
    else:
        problems.append(f"the weights ({WEIGHT_FILES[0]})")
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
    """The error for weights transformers found but could not read (a corrupted copy)."""
    first = (str(err).splitlines() or [type(err).__name__])[0]
    return WeightsFolderError(
        f"{what} weights at {source!r} cannot be read ({type(err).__name__}: {first}): a "
        f"partial or corrupted copy? {fix}"
    )


def hub_offline() -> bool:
    """True when the Hugging Face hub may not be asked (``HF_HUB_OFFLINE`` /
    ``TRANSFORMERS_OFFLINE``)."""
    import os

    from huggingface_hub import constants

    words = [os.environ.get(k, "") for k in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE")]
    return bool(constants.HF_HUB_OFFLINE) or any(
        w.strip().lower() in ("1", "on", "yes", "true") for w in words
    )


def cached_snapshot(hub_id: str) -> Path | None:
    """The Hugging Face cache's snapshot folder of ``hub_id`` (revision ``main``) when it holds
    config.json, else None. Reads the cache only."""
    from huggingface_hub import try_to_load_from_cache

    try:
        found = try_to_load_from_cache(hub_id, "config.json")
    except ValueError:  # not a valid repo id
        return None
    return Path(found).parent if isinstance(found, str) else None


def check_weights(
    name_or_path: str,
    what: str,
    hub_id: str,
    field: str,
    cpu_alternative: str,
    model_type: str,
    tokenizer: bool = False,
) -> tuple[str, bool]:
    """Pre-flight of ``name_or_path`` (no transformers import, no network) -> (source, is_local).

    A local folder must be complete (:func:`check_local_weights`). A hub id must be in the
    Hugging Face cache, complete, when the hub is offline (``HF_HUB_OFFLINE=1``); online, an
    uncached hub id is left to transformers (it downloads). Raises :class:`WeightsFolderError`.
    """
    source, local = weights_source(name_or_path)
    if local:
        check_local_weights(source, what, hub_id, field, cpu_alternative, model_type, tokenizer)
    elif hub_offline():
        snapshot = cached_snapshot(source)
        if snapshot is None:
            raise WeightsFolderError(
                f"{what} weights not found at {source!r}: the hub is offline (HF_HUB_OFFLINE) "
                f"and the Hugging Face cache does not hold them, so pass a local folder instead. "
                + weights_fix(hub_id, field, cpu_alternative)
            )
        check_local_weights(snapshot, what, hub_id, field, cpu_alternative, model_type, tokenizer)
    return source, local


def load_pretrained(model_cls, source: str, what: str, fix: str, strict: bool = False):
    """``model_cls.from_pretrained(source)`` from safetensors only; every failure a
    :class:`WeightsFolderError` ending in ``fix``.

    strict: refuse weights that leave parameters of ``model_cls`` missing (transformers would
    initialise them at random and only warn: a frozen backbone must be the pretrained one).
    """
    try:
        model, info = model_cls.from_pretrained(
            source, use_safetensors=True, output_loading_info=True
        )
    except OSError as err:
        raise WeightsFolderError(
            f"{what} weights not found at {source!r} (transformers said: "
            f"{(str(err).splitlines() or [type(err).__name__])[0]}). {fix}"
        ) from None
    except Exception as err:  # safetensors' SafetensorError, a size mismatch (RuntimeError)
        text = str(err)
        if "mismatch" in text:
            raise WeightsFolderError(
                f"{what} weights at {source!r}: config.json and the weights disagree on tensor "
                "shapes (files of two model sizes in one folder?). " + fix
            ) from None
        raise unreadable_weights_error(what, source, err, fix) from err
    missing = sorted(info.get("missing_keys") or [])
    if strict and missing:
        raise WeightsFolderError(
            f"{what} weights at {source!r} lack {len(missing)} of the model's tensors "
            f"({', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''}): another model's "
            f"weights? {fix}"
        )
    return model
