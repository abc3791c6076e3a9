"""Demo-format pairs without a simulator: synthetic episodes committed the way ``record_pair``
commits (fletcher32 datasets, the h5's sha256 in the json, ``generation`` block), plus a fake
``record_pair`` with the same read-committed-then-append discipline, for the process tests."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import h5py
import numpy as np

from motif_rl.data.synthetic import synthetic_episode, write_pair_file
from motif_rl.data.trajectory_file import (
    copy_checksummed,
    pair_paths,
    read_json,
    seal,
    write_json,
)
from motif_rl.io import atomic_output


def episodes_for(robot: str, task: str, seeds: list[int]) -> list[dict]:
    """One synthetic episode per seed (deterministic in the seed, 12..20 steps)."""
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        out.append(synthetic_episode(robot, task, rng, int(rng.integers(12, 21))))
    return out


def write_sealed_pair(
    root: Path, robot: str, task: str, seeds: list[int], requested: int | None = None
) -> tuple[Path, Path]:
    """Write ``root/<robot>/<task>.h5 + .json`` as the demos commit them; returns the paths."""
    write_pair_file(root, robot, task, episodes_for(robot, task, seeds), seeds)
    h5_path, json_path = pair_paths(root, robot, task)
    with (
        atomic_output(h5_path) as tmp,
        h5py.File(h5_path, "r") as src,
        h5py.File(tmp, "w") as dst,
    ):
        for name in src:
            copy_checksummed(src[name], dst, name)
    meta = read_json(json_path)
    meta["motif"]["generation"] = {
        "requested": len(seeds) if requested is None else requested,
        "base_seed": 0,
        "attempts": len(seeds),
        "successes": len(seeds),
        "seconds": 1.0,
        "failures": {},
    }
    write_json(json_path, seal(meta, h5_path))
    return h5_path, json_path


def fake_record_pair(
    root,
    robot,
    task,
    num,
    base_seed=0,
    max_attempts=None,
    commit_every=10,
    on_progress=None,
    hold_steps=0,
):
    """``record_pair`` without a simulator: seeds continue from the committed episodes read at
    the start; every commit rewrites (episodes committed now) + (new ones), as the real one."""
    root = Path(root)
    _, json_path = pair_paths(root, robot, task)
    start = len(read_json(json_path)["episodes"]) if json_path.exists() else 0
    new = list(range(base_seed + start, base_seed + num))
    while new:
        batch, new = new[:commit_every], new[commit_every:]
        time.sleep(0.5)  # "generation"
        have = (
            [int(e["episode_seed"]) for e in read_json(json_path)["episodes"]]
            if json_path.exists()
            else []
        )
        write_sealed_pair(root, robot, task, have + batch, requested=num)


def main(out: str, num: int) -> None:  # python -c "...main(out, num)": one generate process
    import motif_rl.demos.generate as gen

    gen.record_pair = fake_record_pair
    errors = gen.generate(
        gen.GenerateConfig(
            out=Path(out),
            robots=["panda"],
            tasks=["PushCube"],
            num=num,
            progress=False,
            command="test",
        )
    )
    print("errors:", errors, flush=True)
    sys.exit(1 if errors else 0)
