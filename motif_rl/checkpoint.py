"""Checkpoint directories, shared by every stage. No pickle anywhere: tensors go to
safetensors, everything else to JSON.

    <ckpt>/
      config.json               the full recipe config (RecipeConfig as a dict)
      model.safetensors         network weights (prefixed, e.g. "tokenizer.", "discriminator.")
      normalization.safetensors normalisation statistics (e.g. pose_mean, pose_std)
      manifest.json             stage, dataset, split, git commit, seed, step, versions, and
                                robot_table (robot names, row i = robot_id i at training time)
      train_state.json          (optional) optimiser/scheduler state, step, RNG states ...
      train_state.safetensors   (optional) ... and their tensors

A directory is written under a temporary name next to its destination and renamed into
place, so a crash never leaves a half-written checkpoint under the real name.
``CheckpointManager`` keeps ``<run>/checkpoints/step_XXXXXXXX`` folders plus a ``LATEST``
pointer file (replaced atomically).
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from motif_rl.embodiment.table import RobotTableError, check_robot_table, robot_table, table_rows
from motif_rl.io import atomic_directory, atomic_write_text

CONFIG_FILE = "config.json"
MODEL_FILE = "model.safetensors"
NORMALIZATION_FILE = "normalization.safetensors"
MANIFEST_FILE = "manifest.json"
TRAIN_STATE_JSON = "train_state.json"
TRAIN_STATE_TENSORS = "train_state.safetensors"
LATEST_FILE = "LATEST"
# manifest key of the robot table: robot names, row i = the robot_id i the checkpoint used
ROBOT_TABLE_KEY = "robot_table"


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, incomplete, or does not fit what loads it."""


# -- nested state <-> (JSON tree, flat tensors) --------------------------------------------------
def flatten_state(obj: Any, tensors: dict[str, torch.Tensor], prefix: str = "s") -> Any:
    """JSON-able tree of ``obj`` with every tensor moved into ``tensors`` (by a generated name).

    Tuples and dicts with non-string keys (e.g. optimizer param ids) are tagged so that
    :func:`unflatten_state` restores them exactly.
    """
    if isinstance(obj, torch.Tensor):
        name = f"{prefix}"
        tensors[name] = obj.detach().cpu().contiguous().clone()
        return {"__tensor__": name}
    if isinstance(obj, dict):
        if all(isinstance(k, str) for k in obj):
            return {k: flatten_state(v, tensors, f"{prefix}.{k}") for k, v in obj.items()}
        return {
            "__items__": [[k, flatten_state(v, tensors, f"{prefix}.{k}")] for k, v in obj.items()]
        }
    if isinstance(obj, tuple):
        return {
            "__tuple__": [flatten_state(v, tensors, f"{prefix}.{i}") for i, v in enumerate(obj)]
        }
    if isinstance(obj, list):
        return [flatten_state(v, tensors, f"{prefix}.{i}") for i, v in enumerate(obj)]
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(
        f"cannot store {type(obj).__name__} in a checkpoint without pickle (at {prefix})"
    )


def unflatten_state(tree: Any, tensors: dict[str, torch.Tensor]) -> Any:
    """Inverse of :func:`flatten_state`."""
    if isinstance(tree, dict):
        if set(tree) == {"__tensor__"}:
            return tensors[tree["__tensor__"]]
        if set(tree) == {"__items__"}:
            return {k: unflatten_state(v, tensors) for k, v in tree["__items__"]}
        if set(tree) == {"__tuple__"}:
            return tuple(unflatten_state(v, tensors) for v in tree["__tuple__"])
        return {k: unflatten_state(v, tensors) for k, v in tree.items()}
    if isinstance(tree, list):
        return [unflatten_state(v, tensors) for v in tree]
    return tree


# -- writing ------------------------------------------------------------------------------------
def _write_json(path: Path, data: Any) -> None:
    with open(path, "w") as fh:
        json.dump(data, fh, indent=2, sort_keys=False)
        fh.write("\n")


def _save_tensors(path: Path, tensors: dict[str, torch.Tensor]) -> None:
    save_file({k: v.detach().cpu().contiguous().clone() for k, v in tensors.items()}, str(path))


def save_checkpoint(
    path: str | Path,
    *,
    config: dict[str, Any],
    model_state: dict[str, torch.Tensor],
    normalization: dict[str, torch.Tensor],
    manifest: dict[str, Any],
    train_state: dict[str, Any] | None = None,
) -> Path:
    """Write a checkpoint directory at ``path`` atomically (replacing an existing one).

    The manifest gets this process's robot table (``ROBOT_TABLE_KEY``) unless it has one.
    """
    path = Path(path)
    manifest = {**manifest, ROBOT_TABLE_KEY: list(manifest.get(ROBOT_TABLE_KEY) or robot_table())}
    with atomic_directory(path) as tmp:
        _write_json(tmp / CONFIG_FILE, config)
        _save_tensors(tmp / MODEL_FILE, model_state)
        _save_tensors(tmp / NORMALIZATION_FILE, normalization)
        _write_json(tmp / MANIFEST_FILE, manifest)
        if train_state is not None:
            tensors: dict[str, torch.Tensor] = {}
            tree = flatten_state(train_state, tensors)
            _save_tensors(tmp / TRAIN_STATE_TENSORS, tensors)
            _write_json(tmp / TRAIN_STATE_JSON, tree)
    return path


# -- reading ------------------------------------------------------------------------------------
_LEGACY_WARNED: set[str] = set()


@dataclass
class Checkpoint:
    """A loaded checkpoint directory."""

    path: Path
    config: dict[str, Any]
    model_state: dict[str, torch.Tensor]
    normalization: dict[str, torch.Tensor]
    manifest: dict[str, Any]
    train_state: dict[str, Any] | None

    @property
    def robot_table(self) -> list[str]:
        """Robot names of the checkpoint, row i = its ``robot_id`` i. A checkpoint written before
        tables were stored gets this process's registry order (said once per checkpoint)."""
        saved = self.manifest.get(ROBOT_TABLE_KEY)
        if saved is not None:
            return list(saved)
        if str(self.path) not in _LEGACY_WARNED:
            _LEGACY_WARNED.add(str(self.path))
            print(
                f"[checkpoint] {self.path} has no robot table (written before motif-rl stored "
                f"one): assuming this process's robot order {', '.join(robot_table())}",
                flush=True,
            )
        return robot_table()

    def robot_rows(self, needed: list[str] | tuple[str, ...] = ()) -> list[int]:
        """For each ``robot_id`` of this process, the checkpoint's row of that robot (-1: none).

        Raises :class:`CheckpointError` if the checkpoint names a robot that is not registered
        here, or lacks one of ``needed``.
        """
        try:
            check_robot_table(self.robot_table, f"checkpoint {self.path}", needed)
            return table_rows(self.robot_table, f"checkpoint {self.path}")
        except RobotTableError as err:
            raise CheckpointError(str(err)) from None

    def submodule_state(self, prefix: str) -> dict[str, torch.Tensor]:
        """Weights under ``prefix.`` with the prefix removed (e.g. ``"tokenizer"``)."""
        p = prefix + "."
        return {k[len(p) :]: v for k, v in self.model_state.items() if k.startswith(p)}


def resolve_checkpoint(path: str | Path) -> Path:
    """A checkpoint dir, or a run dir / ``checkpoints`` dir whose ``LATEST`` names one."""
    path = Path(path)
    if (path / MODEL_FILE).is_file():
        return path
    for folder in (path / "checkpoints", path):
        latest = folder / LATEST_FILE
        if latest.is_file():
            target = folder / latest.read_text().strip()
            if (target / MODEL_FILE).is_file():
                return target
            raise CheckpointError(
                f"{latest} points to {target}, which is not a complete checkpoint"
            )
    if not path.exists():
        raise CheckpointError(f"no checkpoint at {path}: the path does not exist")
    raise CheckpointError(
        f"{path} is neither a checkpoint directory (no {MODEL_FILE}) nor a run directory with "
        f"checkpoints/{LATEST_FILE}"
    )


def load_checkpoint(path: str | Path, with_train_state: bool = False) -> Checkpoint:
    """Read a checkpoint (resolving run dirs via ``LATEST``); never unpickles anything."""
    path = resolve_checkpoint(path)
    missing = [
        f
        for f in (CONFIG_FILE, MODEL_FILE, NORMALIZATION_FILE, MANIFEST_FILE)
        if not (path / f).is_file()
    ]
    if missing:
        raise CheckpointError(f"checkpoint {path} is incomplete: missing {', '.join(missing)}")
    with open(path / CONFIG_FILE) as fh:
        config = json.load(fh)
    with open(path / MANIFEST_FILE) as fh:
        manifest = json.load(fh)
    train_state = None
    if with_train_state:
        if not (path / TRAIN_STATE_JSON).is_file():
            raise CheckpointError(
                f"checkpoint {path} has no training state ({TRAIN_STATE_JSON}): it cannot be "
                "resumed"
            )
        with open(path / TRAIN_STATE_JSON) as fh:
            tree = json.load(fh)
        train_state = unflatten_state(tree, load_file(str(path / TRAIN_STATE_TENSORS)))
    return Checkpoint(
        path=path,
        config=config,
        model_state=load_file(str(path / MODEL_FILE)),
        normalization=load_file(str(path / NORMALIZATION_FILE)),
        manifest=manifest,
        train_state=train_state,
    )


def config_differences(
    saved: Any, expected: Any, prefix: str = "", labels: tuple[str, str] = ("in checkpoint", "here")
) -> list[str]:
    """Human-readable ``key: saved <labels[0]>, expected <labels[1]>`` lines where two config
    dicts differ."""
    was, now = labels
    if isinstance(saved, dict) and isinstance(expected, dict):
        out = []
        for key in sorted(set(saved) | set(expected), key=str):
            where = f"{prefix}.{key}" if prefix else str(key)
            if key not in saved:
                out.append(f"{where}: missing {was}, expected {expected[key]!r}")
            elif key not in expected:
                out.append(f"{where}: {saved[key]!r} {was}, unknown {now}")
            else:
                out += config_differences(saved[key], expected[key], where, labels)
        return out
    if isinstance(saved, (list, tuple)) and isinstance(expected, (list, tuple)):
        saved, expected = list(saved), list(expected)
    return [] if saved == expected else [f"{prefix}: {saved!r} {was}, {expected!r} {now}"]


def check_config_matches(
    saved: dict[str, Any], expected: dict[str, Any], what: str, path: str | Path = ""
) -> None:
    """Raise ``CheckpointError`` listing every field where ``saved`` and ``expected`` differ."""
    diffs = config_differences(saved, expected, what)
    if diffs:
        raise CheckpointError(
            f"checkpoint {path} was trained with a different {what} config:\n  "
            + "\n  ".join(diffs)
            + (
                "\nuse the recipe it was trained with (its config.json: "
                f"{Path(path) / CONFIG_FILE}) or retrain"
            )
        )


def load_state_checked(
    module: torch.nn.Module, state: dict[str, torch.Tensor], what: str, path: str | Path = ""
) -> None:
    """``module.load_state_dict(state, strict=True)`` with a message naming
    missing/unexpected/mis-shaped weights."""
    own = module.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = [
        f"{k}: {tuple(state[k].shape)} in checkpoint, {tuple(own[k].shape)} here"
        for k in own
        if k in state and state[k].shape != own[k].shape
    ]
    if missing or unexpected or shapes:
        lines = (
            (
                [f"missing: {', '.join(missing[:8])}{' ...' if len(missing) > 8 else ''}"]
                if missing
                else []
            )
            + (
                [f"unexpected: {', '.join(unexpected[:8])}{' ...' if len(unexpected) > 8 else ''}"]
                if unexpected
                else []
            )
            + shapes[:8]
        )
        raise CheckpointError(
            f"the {what} weights in {path} do not fit this model:\n  " + "\n  ".join(lines)
        )
    module.load_state_dict(state, strict=True)


class CheckpointManager:
    """``<run>/checkpoints/step_XXXXXXXX`` folders, a ``LATEST`` pointer, and pruning to
    ``keep``."""

    def __init__(self, run_dir: str | Path, keep: int = 2):
        self.root = Path(run_dir) / "checkpoints"
        self.keep = keep

    def step_dir(self, step: int) -> Path:
        return self.root / f"step_{step:08d}"

    def latest(self) -> Path | None:
        pointer = self.root / LATEST_FILE
        if not pointer.is_file():
            return None
        target = self.root / pointer.read_text().strip()
        return target if (target / MODEL_FILE).is_file() else None

    def save(self, step: int, **kwargs) -> Path:
        path = save_checkpoint(self.step_dir(step), **kwargs)
        atomic_write_text(self.root / LATEST_FILE, path.name + "\n")
        self._prune(keep_name=path.name)
        return path

    def _prune(self, keep_name: str) -> None:
        steps = sorted(p for p in self.root.glob("step_*") if p.is_dir())
        for old in steps[: max(0, len(steps) - self.keep)]:
            if old.name != keep_name:
                shutil.rmtree(old, ignore_errors=True)
