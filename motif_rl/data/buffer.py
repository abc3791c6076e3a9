"""Demonstrations in a TorchRL ``TensorDictReplayBuffer`` over a ``LazyMemmapStorage``, cached
on disk.

``load_demonstrations(dir, split=...)`` reads the chosen episodes of every pair once,
pads them to the widest robot, and writes them into a memory-mapped storage under
``$MOTIF_HOME/data-cache/<key>/``. The key hashes the source files (h5 size + mtime,
sha256 of each json sidecar), the chosen episodes, the smoothing settings and the cache
format, so a second run with the same inputs maps the files back without touching h5.

Storage rows (N = sum over episodes of T + 1; see :mod:`motif_rl.data.episodes` for the
row layout): PROPRIO (N, P_max) and ACTION (N, A_max) are zero-padded per robot (the
robot's own dims first); every other key keeps its shape from docs/data.md.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage, SliceSampler, TensorDictReplayBuffer

from motif_rl import keys
from motif_rl.data.normalization import NormalizationStats, compute_stats
from motif_rl.data.smoothing import SmoothingConfig, smooth_tcp_poses
from motif_rl.data.split import SplitSelection, SplitSpec, select_episodes
from motif_rl.data.trajectory_file import DataFormatError, find_pair_files, read_pair_file
from motif_rl.io import atomic_directory
from motif_rl.quiet import quiet_third_party

CACHE_FORMAT = 1  # bump when the stored layout changes: old caches are then rebuilt
SUBSETS = ("train", "val")


def padded_dims() -> tuple[int, int]:
    """(P_max, A_max): widest proprio and action dims over the registered robots."""
    from motif_rl.embodiment import get_embodiment, list_embodiments

    specs = [get_embodiment(r) for r in list_embodiments()]
    return max(s.proprio_dim for s in specs), max(s.action_dim for s in specs)


def dim_mask_tables() -> tuple[torch.Tensor, torch.Tensor]:
    """Per-robot masks indexed by robot_id: proprio (R, P_max) and action (R, A_max) bool."""
    from motif_rl.embodiment import get_embodiment, list_embodiments

    p_max, a_max = padded_dims()
    specs = [get_embodiment(r) for r in list_embodiments()]
    p = torch.zeros(len(specs), p_max, dtype=torch.bool)
    a = torch.zeros(len(specs), a_max, dtype=torch.bool)
    for i, s in enumerate(specs):
        p[i, : s.proprio_dim] = True
        a[i, : s.action_dim] = True
    return p, a


def default_cache_root() -> Path:
    from motif_rl.paths import motif_home

    return Path(os.environ.get("MOTIF_DATA_CACHE", motif_home() / "data-cache")).expanduser()


@dataclass(frozen=True)
class EpisodeRecord:
    """Where one episode of the dataset lives: in the storage and in its source file."""

    episode_id: int  # EPISODE_ID in the storage (0..num_episodes-1)
    robot: str
    task: str
    position: int  # position in its file (0 = first demo)
    maniskill_episode_id: int  # h5 group traj_<id>
    seed: int
    start: int  # first storage row
    length: int  # rows = T + 1
    source: str


class DemoDataset:
    """A loaded set of demonstrations. Read :attr:`data` (memory-mapped TensorDict, (N,)),
    sample with :class:`~motif_rl.data.windows.StageIWindows` & co., or use :attr:`buffer`.

    Attributes:
        storage: the ``LazyMemmapStorage`` holding all rows.
        data: its TensorDict (N,), memory-mapped.
        episodes: one :class:`EpisodeRecord` per episode, in storage order.
        selection: the split's choice (``selection.to_manifest()`` for the run manifest).
        stats: per-robot min/max normalisation stats of this dataset.
        instructions: instruction_id -> text.
        from_cache: True when this load mapped an existing cache instead of parsing h5.
    """

    def __init__(self, cache_dir: Path, meta: dict, storage: LazyMemmapStorage, from_cache: bool):
        self.cache_dir = cache_dir
        self.storage = storage
        self.data: TensorDict = TensorDict.load_memmap(
            cache_dir / "storage"
        )  # same files, mapped again: no copy
        self.episodes = [EpisodeRecord(**e) for e in meta["episodes"]]
        self.selection_manifest = meta["selection"]
        self.stats = NormalizationStats.from_json(meta["stats"])
        self.instructions = {int(k): v for k, v in meta["instructions"].items()}
        self.subset = meta["subset"]
        self.max_proprio_dim, self.max_action_dim = meta["padded_dims"]
        self.rgb_keys = tuple(meta["rgb_keys"])
        self.from_cache = from_cache

    def __len__(self) -> int:
        return len(self.storage)

    @property
    def num_episodes(self) -> int:
        return len(self.episodes)

    @property
    def pairs(self) -> list[str]:
        return list(self.selection_manifest["pairs"])

    def manifest(self) -> dict:
        """What a run's manifest records about its data."""
        return {
            "cache_dir": str(self.cache_dir),
            "subset": self.subset,
            "num_episodes": self.num_episodes,
            "num_steps": len(self),
            **self.selection_manifest,
        }

    def make_buffer(
        self, *, slice_len: int, num_slices: int, replacement: bool = True, seed: int | None = None
    ) -> TensorDictReplayBuffer:
        """A ``TensorDictReplayBuffer`` over this storage whose ``SliceSampler`` draws
        ``num_slices`` windows of ``slice_len`` rows ([B, L] layout, padded + masked past the
        episode end with ``("collector", "mask")``)."""
        common = dict(
            slice_len=slice_len,
            strict_length=False,
            output_layout="batch_time",
            init_key=None,
            truncated_key=None,
        )
        if replacement:
            # span=(False, True): a window may start at any row and run past the episode end.
            sampler = SliceSampler(
                span=(False, True), end_key=keys.DONE, cache_values=True, **common
            )
        else:
            from torchrl.data import SliceSamplerWithoutReplacement

            # No ``span`` in this variant (torchrl 0.15): windows of long episodes end inside them.
            sampler = SliceSamplerWithoutReplacement(
                ends=self.data[keys.DONE].reshape(-1).clone(), **common
            )
        gen = torch.Generator().manual_seed(seed) if seed is not None else None
        return TensorDictReplayBuffer(
            storage=self.storage, sampler=sampler, batch_size=slice_len * num_slices, generator=gen
        )

    @property
    def buffer(self) -> TensorDictReplayBuffer:
        """Default buffer: 128 windows of 32 rows per ``buffer.sample()`` (raw rows, no KTC)."""
        return self.make_buffer(slice_len=32, num_slices=128)


def _registered_robots() -> list[str]:
    from motif_rl.embodiment import list_embodiments

    return list(list_embodiments())


def _cache_key(
    pairs: dict, selection: SplitSelection, subset: str, smoothing: SmoothingConfig
) -> str:
    payload = {
        "format": CACHE_FORMAT,
        "subset": subset,
        "smoothing": asdict(smoothing),
        "padded_dims": padded_dims(),
        # ROBOT_ID values are registry indices: another registration order is another cache
        "robots": _registered_robots(),
        "pairs": {
            name: {"file": pairs[name].fingerprint(), "positions": list(getattr(sel, subset))}
            for name, sel in selection.pairs.items()
        },
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:20]


def _open(cache_dir: Path, from_cache: bool) -> DemoDataset:
    meta = json.loads((cache_dir / "meta.json").read_text())
    n = meta["num_steps"]
    storage = LazyMemmapStorage(n, scratch_dir=cache_dir / "storage", existsok=True)
    storage.loads(cache_dir / "storage")  # maps the files in place (same path: no copy)
    return DemoDataset(cache_dir, meta, storage, from_cache)


def load_demonstrations(
    dataset_dir: str | Path,
    split: SplitSpec | None = None,
    *,
    subset: str = "train",
    smoothing: SmoothingConfig | None = None,
    cache_root: str | Path | None = None,
    rebuild: bool = False,
    progress: bool = True,
) -> DemoDataset:
    """Load the demonstrations of ``dataset_dir`` chosen by ``split`` (None = every episode).

    Args:
        dataset_dir: folder with ``<robot>/<Task>.h5`` + ``.json`` files.
        split: allocation table + K (:class:`~motif_rl.data.split.SplitSpec`).
        subset: "train" (the kept episodes) or "val" (the validation episodes after them).
        smoothing: optional Kalman/RTS smoothing of TCP poses (off by default).
        cache_root: where memmap caches live (default ``$MOTIF_DATA_CACHE`` or
            ``$MOTIF_HOME/data-cache``).
        rebuild: ignore an existing cache and parse the h5 files again.
        progress: show a progress bar while parsing (motif_rl.progress).
    """
    quiet_third_party()
    if subset not in SUBSETS:
        raise ValueError(f"subset must be one of {SUBSETS}, got {subset!r}")
    smoothing = smoothing or SmoothingConfig()
    files = find_pair_files(dataset_dir)
    # Cache look-up from the json sidecars + file stats only; h5 is opened on a miss.
    pair_files = [read_pair_file(p, check_h5=False) for p in files]
    selection = select_episodes(pair_files, split)
    pairs = {pf.pair: pf for pf in pair_files}
    if not any(getattr(sel, subset) for sel in selection.pairs.values()):
        if subset == "val" and split is not None and split.val_fraction > 0:
            counts = ", ".join(
                f"{n}: {len(s.train)} kept of {s.available}" for n, s in selection.pairs.items()
            )
            raise ValueError(
                f"no validation episodes in {dataset_dir}: data.val_fraction={split.val_fraction} "
                "takes them from the demos after the kept ones, but every pair's demos are all "
                f"kept for training ({counts}); generate more demos per pair or set "
                "data.val_fraction=0"
            )
        raise ValueError(
            f"the split leaves no {subset!r} episodes in {dataset_dir} (val needs "
            "data.val_fraction > 0 and spare demos)"
        )
    root = Path(cache_root) if cache_root is not None else default_cache_root()
    cache_dir = root / _cache_key(pairs, selection, subset, smoothing)
    if (cache_dir / "meta.json").exists() and not rebuild:
        return _open(cache_dir, from_cache=True)
    pairs = {pf.pair: pf for pf in (read_pair_file(p) for p in files)}
    chosen = [
        (pairs[name], pos) for name, sel in selection.pairs.items() for pos in getattr(sel, subset)
    ]
    _build(cache_dir, chosen, selection, subset, smoothing, progress)
    return _open(cache_dir, from_cache=False)


def _build(
    cache_dir: Path,
    chosen: list,
    selection: SplitSelection,
    subset: str,
    smoothing: SmoothingConfig,
    progress: bool,
) -> None:
    import h5py

    from motif_rl.data.episodes import read_episode
    from motif_rl.data.trajectory_file import CAMERAS
    from motif_rl.embodiment import list_embodiments
    from motif_rl.envs.spec import instruction_index
    from motif_rl.progress import progress_bar

    p_max, a_max = padded_dims()
    cams = set(CAMERAS)
    for pf, _ in chosen:
        cams &= set(pf.cameras)
    cameras = tuple(c for c in CAMERAS if c in cams)
    n_rows = sum(pf.episodes[pos].num_steps + 1 for pf, pos in chosen)

    # Built in a temp folder and swapped in whole (a rebuild replaces the old cache).
    with atomic_directory(cache_dir) as tmp:
        storage = LazyMemmapStorage(n_rows, scratch_dir=tmp / "storage", existsok=True)
        records, row, handles = [], 0, {}
        try:
            for i, (pf, pos) in enumerate(
                progress_bar(chosen, desc="[data] reading demos", disable=not progress, unit="ep")
            ):
                if pf.h5_path not in handles:
                    for h in handles.values():
                        h.close()
                    handles = {pf.h5_path: h5py.File(pf.h5_path, "r")}
                ep = pf.episodes[pos]
                td = read_episode(pf, ep, i, h5_file=handles[pf.h5_path], cameras=cameras)
                if smoothing.enabled:
                    td[keys.TCP_POSE] = torch.from_numpy(
                        smooth_tcp_poses(td[keys.TCP_POSE].numpy(), smoothing)
                    )
                n = td.shape[0]
                td[keys.PROPRIO] = torch.nn.functional.pad(
                    td[keys.PROPRIO], (0, p_max - td[keys.PROPRIO].shape[-1])
                )
                td[keys.ACTION] = torch.nn.functional.pad(
                    td[keys.ACTION], (0, a_max - td[keys.ACTION].shape[-1])
                )
                storage.set(torch.arange(row, row + n), td)
                records.append(
                    EpisodeRecord(
                        episode_id=i,
                        robot=pf.robot,
                        task=pf.task,
                        position=pos,
                        maniskill_episode_id=ep.episode_id,
                        seed=ep.seed,
                        start=row,
                        length=n,
                        source=str(pf.h5_path),
                    )
                )
                row += n
        finally:
            for h in handles.values():
                h.close()
        storage.dumps(tmp / "storage")
        data = TensorDict.load_memmap(tmp / "storage")
        stats = compute_stats(
            data[keys.PROPRIO], data[keys.ACTION], data[keys.ROBOT_ID], list_embodiments()
        )
        instructions = {instruction_index(pf.task): pf.instruction for pf, _ in chosen}
        meta = {
            "format": CACHE_FORMAT,
            "subset": subset,
            "num_steps": n_rows,
            "padded_dims": [p_max, a_max],
            "rgb_keys": [CAMERAS[c] for c in cameras],
            "episodes": [asdict(r) for r in records],
            "selection": selection.to_manifest(),
            "stats": stats.to_json(),
            "instructions": {str(k): v for k, v in sorted(instructions.items())},
            "smoothing": asdict(smoothing),
        }
        (tmp / "meta.json").write_text(json.dumps(meta))
        del storage, data


__all__ = [
    "DataFormatError",
    "DemoDataset",
    "EpisodeRecord",
    "dim_mask_tables",
    "load_demonstrations",
    "padded_dims",
]
