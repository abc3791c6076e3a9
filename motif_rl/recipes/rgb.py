"""RGB observations for recipes whose Stage II encoders see images (``predictor.encoders.vision``).

Demonstrations are recorded state-only (``motif-rl demos generate``). When a recipe's vision
encoder needs camera images the dataset lacks, the pipeline's ``render`` step replays the
episodes the split uses through ``motif_rl.demos.render.render_pairs`` (``run.demo_workers``
processes, one pair each at a time) into a content-addressed copy
(``<runs>/_stages/render/<hash>/``) that Stages II and III then read; Stage I keeps the state
dataset (it reads TCP poses only). A dataset that already holds the cameras is used as is.

    per pair: episodes rendered = n + ceil(val_fraction * n),  n = K (Few) or data.full_demos (Full)
"""

from __future__ import annotations

import math
from pathlib import Path

from motif_rl.config import RecipeConfig


def vision_cameras(cfg: RecipeConfig) -> list[str]:
    """Image keys (``rgb_base``, ``rgb_wrist``) the recipe's encoders read (Stage II's vision
    encoder and the policy's own, ``policy.model.context`` with "images"); [] without vision (or
    for the state-based DP)."""
    if cfg.run.method != "motif":
        return []
    enc = cfg.predictor.encoders
    cameras = list(enc.cameras) if enc.vision != "none" else []
    return cameras + [c for c in cfg.policy.model.own_cameras if c not in cameras]


def allocated_pairs(cfg: RecipeConfig) -> list[tuple[str, str, str]]:
    """(robot, task, kind) of every pair the allocation uses."""
    return [
        (r, t, kind)
        for r, row in cfg.data.allocation.items()
        for t, kind in row.items()
        if kind != "none"
    ]


def episodes_needed(cfg: RecipeConfig, kind: str) -> int:
    """Training + validation episodes the split takes from a pair of ``kind``."""
    n = cfg.data.shots if kind == "few" else cfg.data.full_demos
    return n + math.ceil(cfg.data.val_fraction * n)


def _uids(cameras: list[str]) -> list[str]:
    from motif_rl.data.trajectory_file import CAMERAS

    by_key = {key: uid for uid, key in CAMERAS.items()}
    return [by_key[c] for c in cameras]


def missing_cameras(
    dataset_dir: str | Path, pairs: list[tuple[str, str]], cameras: list[str]
) -> dict[str, list[str]]:
    """``{"robot/Task": [camera uids its first episode lacks]}`` for the pairs missing any of
    ``cameras``."""
    import h5py

    from motif_rl.data.trajectory_file import pair_paths

    missing = {}
    for robot, task in pairs:
        h5, _ = pair_paths(dataset_dir, robot, task)
        if not h5.is_file():
            raise RuntimeError(
                f"{h5} does not exist: data.dataset_dir has no demos of {robot}/{task} (generate "
                "them, or fix data.allocation)"
            )
        with h5py.File(h5, "r") as f:
            groups = sorted(k for k in f.keys() if k.startswith("traj_"))
            lacking = [
                uid
                for uid in _uids(cameras)
                if not groups or f"{groups[0]}/obs/sensor_data/{uid}/rgb" not in f
            ]
        if lacking:
            missing[f"{robot}/{task}"] = lacking
    return missing


def _rendered_count(dst: Path, robot: str, task: str) -> int:
    from motif_rl.data.trajectory_file import pair_paths, read_json

    _, js = pair_paths(dst, robot, task)
    if not js.is_file():
        return 0
    meta = read_json(js)
    return len(meta.get("episodes", [])) if meta.get("motif", {}).get("obs") == "rgb" else 0


def render_recipe_dataset(cfg: RecipeConfig, src: str | Path, dst: str | Path) -> Path:
    """Render the episodes the split of ``cfg`` uses from ``src`` into ``dst`` (pairs already
    there are kept), ``cfg.run.demo_workers`` processes rendering one pair each at a time."""
    from motif_rl.data.trajectory_file import pair_paths, read_json
    from motif_rl.demos.render import render_pairs

    src, dst = Path(src), Path(dst)
    dst.mkdir(parents=True, exist_ok=True)
    jobs = []
    for robot, task, kind in allocated_pairs(cfg):
        available = len(read_json(pair_paths(src, robot, task)[1])["episodes"])
        want = min(episodes_needed(cfg, kind), available)
        have = _rendered_count(dst, robot, task)
        if have >= want:
            print(
                f"[run] render {robot}/{task}: {have} episodes with RGB already in {dst}",
                flush=True,
            )
            continue
        jobs.append((robot, task, want))
    if jobs:
        render_pairs(src, dst, jobs, cfg.run.demo_workers, prefix="[run]")
    return dst
