"""The window sources every training loop draws from (Stage I, II, III and the DP baseline).

A source hands out random window batches as TensorDicts with the keys of ``motif_rl.keys``,
drawing only from the ``torch.Generator`` it is given (``buffer.set_rng``), so a seeded run
repeats and a resumed run continues exactly::

    data config --load_split("train" | "val")--> DemoDataset --WindowSource(stage)--> sample(B, gen)

    stage        sampler (motif_rl.data.windows)   batch                           windows/epoch
    tokenizer    StageIWindows                     pose window (B, H_s, 9|10) + ids rows
    predictor    StageIIWindows                    observation at t + pose window  rows - episodes
    policy       StageIIIWindows                   + action chunk (B, H_a, A_max)  rows - episodes

Stages II/III never start a window on an episode's final row (it has no action).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import torch
from tensordict import TensorDictBase

from motif_rl import keys
from motif_rl.config import DataConfig
from motif_rl.data.buffer import DemoDataset, load_demonstrations
from motif_rl.data.split import SplitSpec
from motif_rl.data.windows import StageIIIWindows, StageIIWindows, StageIWindows

STAGES = ("tokenizer", "predictor", "policy")


class WindowSource:
    """Random window batches of one stage over one loaded split (one sampler per batch size).

    stage: "tokenizer" (Stage I), "predictor" (Stage II) or "policy" (Stage III and the DP
    baseline); include_rgb: Stage II also returns the camera images; pair_balance: P(pair) ~
    n_p^pair_balance (``train.pair_balance``; 1 = every episode equally likely);
    gripper_channel: pose windows carry the gripper state (``tokenizer.model.gripper_channel``).
    """

    def __init__(
        self,
        dataset: DemoDataset,
        data: DataConfig,
        stage: str,
        include_rgb: bool = False,
        pair_balance: float = 1.0,
        gripper_channel: bool = False,
    ):
        if stage not in STAGES:
            raise ValueError(
                f"unknown stage {stage!r}; window sources exist for {', '.join(STAGES)}"
            )
        self.dataset, self.data, self.stage, self.include_rgb = dataset, data, stage, include_rgb
        self.pair_balance, self.gripper_channel = pair_balance, gripper_channel
        self._samplers: dict[int, StageIWindows] = {}
        # an epoch covers every start row; Stages II/III skip each episode's final row
        self.num_windows = len(dataset) - (0 if stage == "tokenizer" else dataset.num_episodes)

    def _make_sampler(self, batch_size: int):
        d = self.data
        if self.stage == "tokenizer":
            return StageIWindows(
                self.dataset,
                batch_size,
                window=d.window_size,
                ktc=d.ktc,
                replacement=True,
                pair_balance=self.pair_balance,
                gripper_channel=self.gripper_channel,
            )
        if self.stage == "predictor":
            return StageIIWindows(
                self.dataset,
                batch_size,
                window=d.window_size,
                ktc=d.ktc,
                include_rgb=self.include_rgb,
                pair_balance=self.pair_balance,
                gripper_channel=self.gripper_channel,
            )
        return StageIIIWindows(
            self.dataset,
            batch_size,
            window=d.window_size,
            action_horizon=d.action_horizon,
            ktc=d.ktc,
            pair_balance=self.pair_balance,
            gripper_channel=self.gripper_channel,
        )

    def sample(self, batch_size: int, generator: torch.Generator) -> TensorDictBase:
        """A (B,) TensorDict of windows drawn with ``generator``."""
        sampler = self._samplers.get(batch_size)
        if sampler is None:
            sampler = self._samplers[batch_size] = self._make_sampler(batch_size)
        sampler.buffer.set_rng(generator)
        sampler.generator = generator
        return sampler.sample()


def synthetic_dataset_dir(data: DataConfig) -> Path:
    """Generate (once) the synthetic dataset ``data`` describes; its folder under
    ``$MOTIF_HOME``."""
    from motif_rl.data.synthetic import write_synthetic_dataset
    from motif_rl.paths import motif_home

    kept = max(data.full_demos, data.shots)
    per_pair = kept + math.ceil(data.val_fraction * kept)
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
            f"[data] generating the synthetic dataset in {out} "
            f"({len(robots)} robots x {len(tasks)} tasks x {per_pair} episodes)"
        )
        write_synthetic_dataset(out, **params)
    return out


def dataset_folder(data: DataConfig) -> Path:
    """The folder ``data`` reads: the (cached) synthetic dataset, or ``data.dataset_dir``."""
    folder = synthetic_dataset_dir(data) if data.source == "synthetic" else Path(data.dataset_dir)
    if data.source == "demos" and not folder.is_dir():
        raise RuntimeError(
            f"data.dataset_dir={str(folder)!r} does not exist: generate demonstrations "
            "(`motif-rl demos generate`) or use data.source=synthetic"
        )
    if data.source == "demos":
        check_dataset_hold_steps(folder, data.hold_steps)
    return folder


def check_dataset_hold_steps(folder: Path, hold_steps: int) -> None:
    """Fail when the dataset's manifest records another ``hold_steps`` than the config, so a
    stage's recorded config says what its demos are (no manifest: nothing to compare)."""
    from motif_rl.data.trajectory_file import MANIFEST, read_json

    manifest = Path(folder) / MANIFEST
    if not manifest.is_file():
        return
    recorded = int(read_json(manifest).get("hold_steps", 0))
    if recorded != hold_steps:
        raise RuntimeError(
            f"data.dataset_dir={str(folder)!r} was generated with --hold-steps {recorded}, the "
            f"config says data.hold_steps={hold_steps}: set data.hold_steps={recorded} to train "
            "on it, or point data.dataset_dir at demos made with that setting"
        )


def load_split(data: DataConfig, subset: str, progress: bool = True) -> DemoDataset:
    """The ``subset`` ("train" | "val") episodes of ``data``'s interleaved split."""
    spec = SplitSpec(
        allocation=data.allocation,
        shots=data.shots,
        full_demos=data.full_demos,
        val_fraction=data.val_fraction,
    )
    return load_demonstrations(dataset_folder(data), spec, subset=subset, progress=progress)


def check_cameras(dataset: DemoDataset, cameras: list[str], folder) -> None:
    """Fail clearly when the recipe's vision encoders want images the dataset does not hold."""
    missing = [c for c in cameras if c not in dataset.rgb_keys]
    if missing:
        raise ValueError(
            "predictor.encoders.vision (or policy.model.context with 'images') needs camera "
            f"images {missing}, but the demonstrations "
            f"in {folder} have {list(dataset.rgb_keys) or 'no images'}: render them "
            f"(`motif-rl demos render {folder} --out {folder}-rgb`, then "
            f"data.dataset_dir={folder}-rgb; `motif-rl run --recipe` renders what its split uses "
            "by itself), or set predictor.encoders.vision=none and predictor.encoders.state=true "
            "(the state observation, and no 'images' in policy.model.context)"
        )


def make_sources(
    data: DataConfig,
    stage: str,
    cameras: list[str] | None = None,
    progress: bool = True,
    pair_balance: float = 1.0,
    gripper_channel: bool = False,
) -> tuple[WindowSource, WindowSource]:
    """(train, validation) sources of ``stage`` for ``data``.

    cameras: image keys Stage II's vision encoder needs (None: no images). pair_balance: of the
    training windows only (validation stays uniform over episodes). Validation windows
    come from the episodes after each pair's kept ones (``data.val_fraction``); with
    val_fraction=0 the training source is reused (its numbers then say nothing about held-out data).
    gripper_channel: both sources' pose windows carry the gripper state (the recipe's
    ``tokenizer.model.gripper_channel``).
    """
    include_rgb = bool(cameras)
    train_ds = load_split(data, "train", progress=progress)
    if include_rgb:
        check_cameras(train_ds, cameras, dataset_folder(data))
    train = WindowSource(train_ds, data, stage, include_rgb, pair_balance, gripper_channel)
    if data.val_fraction == 0:
        return train, train
    val_ds = load_split(data, "val", progress=progress)
    # normalised with the training split's min/max, as the trained actor normalises: validation
    # losses are then in the units of the training loss (not in the held-out episodes' own range)
    val_ds.stats = train_ds.stats
    return train, WindowSource(val_ds, data, stage, include_rgb, gripper_channel=gripper_channel)


@torch.no_grad()
def pose_statistics(
    source: WindowSource, generator: torch.Generator, batches: int = 16, batch_size: int = 256
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-dimension mean and std (D,) of POSE_WINDOW over the real steps of a few batches."""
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
