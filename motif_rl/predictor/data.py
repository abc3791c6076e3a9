"""Stage II samples for the training loop: observation at t + the pose window from t.

``StageIIWindowSource.sample(B, generator)`` -> TensorDict (B,) from ``StageIIWindows``
(TASK_STATE, TASK_STATE_MASK, TCP_POSE, RGB keys when the dataset has them, POSE_WINDOW,
WINDOW_PROGRESS, WINDOW_MASK, ROBOT_ID, TASK_ID, INSTRUCTION_ID, ...), drawing only from the
loop's generator (exact resume), like Stage I's ``StageIWindowSource``.
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDictBase

from motif_rl.config.schema import DataConfig


class StageIIWindowSource:
    def __init__(self, dataset, window: int, ktc: bool, include_rgb: bool):
        self.dataset, self.window, self.ktc, self.include_rgb = dataset, window, ktc, include_rgb
        self._samplers: dict[int, object] = {}
        self.num_windows = len(dataset) - dataset.num_episodes  # start rows with a real action

    def sample(self, batch_size: int, generator: torch.Generator) -> TensorDictBase:
        from motif_rl.data.windows import StageIIWindows

        sampler = self._samplers.get(batch_size)
        if sampler is None:
            sampler = self._samplers[batch_size] = StageIIWindows(
                self.dataset,
                batch_size,
                window=self.window,
                ktc=self.ktc,
                include_rgb=self.include_rgb,
            )
        sampler.buffer.set_rng(generator)
        return sampler.sample()


def check_cameras(dataset, cameras: list[str], folder) -> None:
    """Fail clearly when the recipe's vision encoder wants images the dataset does not hold."""
    missing = [c for c in cameras if c not in dataset.rgb_keys]
    if missing:
        raise ValueError(
            f"predictor.encoders.vision needs camera images {missing}, but the demonstrations in {folder} have "
            f"{list(dataset.rgb_keys) or 'no images'}: record demos with RGB cameras, or set predictor.encoders.vision=none "
            "and predictor.encoders.state=true (the state observation)"
        )


def make_stage2_sources(
    data: DataConfig, cameras: list[str] | None, progress: bool = True
) -> tuple[StageIIWindowSource, StageIIWindowSource]:
    """(train, held-out) Stage II sources; ``cameras`` = image keys the vision encoder needs (None = no vision)."""
    from motif_rl.data.buffer import load_demonstrations
    from motif_rl.data.split import SplitSpec
    from motif_rl.train.windows import synthetic_dataset_dir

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
    want_rgb = bool(cameras)
    train_ds = load_demonstrations(folder, spec, subset="train", progress=progress)
    if want_rgb:
        check_cameras(train_ds, cameras, folder)
    train = StageIIWindowSource(train_ds, data.window_size, data.ktc, want_rgb)
    if data.val_fraction == 0:
        return train, train
    return train, StageIIWindowSource(
        load_demonstrations(folder, spec, subset="val", progress=progress),
        data.window_size,
        data.ktc,
        want_rgb,
    )
