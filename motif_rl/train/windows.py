"""What the training loops need from a data source, and the adapter onto ``motif_rl.data``.

A ``WindowSource`` hands out random window batches as TensorDicts with the keys of
``motif_rl.keys`` (POSE_WINDOW, WINDOW_PROGRESS, WINDOW_MASK, ROBOT_ID, INSTRUCTION_ID,
TASK_ID, ...), drawing only from the ``torch.Generator`` it is given, so a seeded run
repeats and a resumed run continues exactly.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Protocol

import torch
from tensordict import TensorDictBase

from motif_rl.config.schema import DataConfig


class WindowSource(Protocol):
    num_windows: int  # how many distinct windows an epoch covers

    def sample(
        self, batch_size: int, generator: torch.Generator
    ) -> TensorDictBase:  # (B,) TensorDict
        ...


class StageIWindowSource:
    """``WindowSource`` over ``motif_rl.data.windows.StageIWindows`` (one sampler per batch size).

    Each ``sample`` hands ``generator`` to the replay buffer (``buffer.set_rng``), so the
    window draw comes from the loop's generator and resumes exactly.
    """

    def __init__(self, dataset, window: int, ktc: bool):
        self.dataset, self.window, self.ktc = dataset, window, ktc
        self._samplers: dict[int, object] = {}
        self.num_windows = len(dataset)

    def sample(self, batch_size: int, generator: torch.Generator) -> TensorDictBase:
        from motif_rl.data.windows import StageIWindows

        sampler = self._samplers.get(batch_size)
        if sampler is None:
            sampler = self._samplers[batch_size] = StageIWindows(
                self.dataset, batch_size, window=self.window, ktc=self.ktc, replacement=True
            )
        sampler.buffer.set_rng(generator)
        return sampler.sample()


def synthetic_dataset_dir(data: DataConfig) -> Path:
    """Generate (once) the synthetic dataset ``data`` describes; return its folder under ``$MOTIF_HOME``."""
    import hashlib
    import json

    from motif_rl.data.synthetic import write_synthetic_dataset
    from motif_rl.paths import motif_home

    per_pair = max(data.full_demos, data.shots) + math.ceil(
        data.val_fraction * max(data.full_demos, data.shots)
    )
    robots = list(data.allocation)
    tasks = list(dict.fromkeys(t for row in data.allocation.values() for t in row))
    params = {
        "robots": robots,
        "tasks": tasks,
        "episodes_per_pair": per_pair,
        "min_steps": data.synthetic_min_steps,
        "max_steps": data.synthetic_max_steps,
        "seed": data.synthetic_seed,
        "pose_noise": data.synthetic_pose_noise,
    }
    key = hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:16]
    out = motif_home() / "synthetic" / key
    if not (out / "manifest.json").is_file():
        print(
            f"[data] generating the synthetic dataset in {out} ({len(robots)} robots x {len(tasks)} tasks x {per_pair} episodes)"
        )
        write_synthetic_dataset(out, **params)
    return out


def make_window_sources(
    data: DataConfig, seed: int, progress: bool = True
) -> tuple[StageIWindowSource, StageIWindowSource]:
    """(train, validation) Stage I window sources for ``data``, loaded with ``motif_rl.data``.

    ``source="synthetic"`` generates the dataset first (cached). Validation windows come from
    the episodes after each pair's kept ones (``data.val_fraction``); with val_fraction=0 the
    training windows are reused (and the validation numbers say nothing about held-out data).
    """
    from motif_rl.data.buffer import load_demonstrations
    from motif_rl.data.split import SplitSpec

    folder = synthetic_dataset_dir(data) if data.source == "synthetic" else Path(data.dataset_dir)
    if data.source == "demos" and not folder.is_dir():
        raise RuntimeError(
            f"data.dataset_dir={str(folder)!r} does not exist: generate demonstrations (`motif-rl demos generate`) or use data.source=synthetic"
        )
    spec = SplitSpec(
        allocation=data.allocation,
        shots=data.shots,
        full_demos=data.full_demos,
        val_fraction=data.val_fraction,
    )
    train = StageIWindowSource(
        load_demonstrations(folder, spec, subset="train", progress=progress),
        data.window_size,
        data.ktc,
    )
    if data.val_fraction == 0:
        return train, train
    val = StageIWindowSource(
        load_demonstrations(folder, spec, subset="val", progress=progress),
        data.window_size,
        data.ktc,
    )
    return train, val


@torch.no_grad()
def pose_statistics(
    source: WindowSource, generator: torch.Generator, batches: int = 16, batch_size: int = 256
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-dimension mean and std (D,) of POSE_WINDOW over the real steps of a few batches."""
    from motif_rl import keys

    total, sq, count = 0.0, 0.0, 0.0
    for _ in range(batches):
        batch = source.sample(batch_size, generator)
        x = batch.get(keys.POSE_WINDOW).double()
        w = batch.get(keys.WINDOW_MASK).double()[..., None]
        total = total + (x * w).sum((0, 1))
        sq = sq + (x.pow(2) * w).sum((0, 1))
        count = count + w.sum()
    mean = total / count
    std = (sq / count - mean.pow(2)).clamp_min(0).sqrt()
    return mean.float(), std.float()
