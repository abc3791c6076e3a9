"""Add RGB camera observations to a state-only dataset by replaying its env states.

Our own replay rather than ``mani_skill.trajectory.replay_trajectory``: it keeps every
dataset field (``progress``, the ``motif`` block) and only adds
``obs/sensor_data/<camera>/rgb`` (T+1, H, W, 3) uint8 per trajectory.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from motif_rl.data.trajectory_check import validate_pair
from motif_rl.data.trajectory_file import (
    MANIFEST,
    copy_checksummed,
    pair_paths,
    read_json,
    seal,
    write_json,
)
from motif_rl.demos.inspect import dataset_pairs
from motif_rl.io import atomic_output, folder_lock, output_folder


def render_pair(
    src: Path, dst: Path, robot: str, task: str, max_episodes: int | None = None
) -> int:
    """Write ``dst``'s copy of one pair with RGB observations; returns the episodes rendered."""
    import h5py
    from mani_skill.trajectory.utils import index_dict
    from mani_skill.utils import common

    from motif_rl.envs import make_maniskill_env
    from motif_rl.progress import progress_bar

    summary = validate_pair(src, robot, task, full=True)
    src_h5, src_json = pair_paths(src, robot, task)
    dst_h5, dst_json = pair_paths(dst, robot, task)
    meta = read_json(src_json)
    count = summary.episodes if max_episodes is None else min(max_episodes, summary.episodes)
    env = make_maniskill_env(robot, task, obs="rgb")
    base = env.unwrapped
    try:
        with (
            atomic_output(dst_h5) as tmp,
            h5py.File(src_h5, "r") as fin,
            h5py.File(tmp, "w") as fout,
        ):
            for k in progress_bar(range(count), desc=f"render {robot}/{task}", unit="ep"):
                name = f"traj_{k}"
                copy_checksummed(fin[name], fout, name)
                env.reset(**meta["episodes"][k]["reset_kwargs"])
                states = _load_group(fin[name]["env_states"])
                frames: dict[str, list[np.ndarray]] = {}
                for t in range(fin[name]["actions"].shape[0] + 1):
                    base.set_state_dict(common.batch(index_dict(states, t)))
                    obs = base.get_obs()
                    for cam, data in obs["sensor_data"].items():
                        frames.setdefault(cam, []).append(common.to_numpy(data["rgb"][0]))
                for cam, images in frames.items():
                    fout.create_dataset(
                        f"{name}/obs/sensor_data/{cam}/rgb",
                        data=np.stack(images),
                        dtype=np.uint8,
                        compression="gzip",
                        compression_opts=4,
                        fletcher32=True,
                    )
    finally:
        env.close()
    meta["episodes"] = meta["episodes"][:count]
    meta["motif"]["obs"] = "rgb"
    meta["motif"]["rendered_from"] = str(src_h5)
    write_json(dst_json, seal(meta, dst_h5))
    return count


def _load_group(group) -> dict:
    return {k: _load_group(v) if hasattr(v, "keys") else v[()] for k, v in group.items()}


def render_dataset(src, dst, robots=None, tasks=None, max_episodes: int | None = None) -> None:
    """Render every selected pair of dataset ``src`` into the new dataset ``dst``."""
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise FileExistsError(
            "render writes a new dataset: --out must differ from the source directory"
        )
    output_folder(dst)
    with folder_lock(dst / ".lock", f"rendering into {dst}", prefix="[demos]"):
        _render_into(src, dst, robots, tasks, max_episodes)


def _render_into(src: Path, dst: Path, robots, tasks, max_episodes: int | None) -> None:
    pairs = [
        (r, t)
        for r, t in dataset_pairs(src)
        if (robots is None or r in robots) and (tasks is None or t in tasks)
    ]
    if not pairs:
        raise KeyError(f"{src}: no pairs match robots={robots} tasks={tasks}")
    for robot, task in pairs:
        render_pair(src, dst, robot, task, max_episodes)
    if (src / MANIFEST).exists():
        manifest = read_json(src / MANIFEST)
        manifest["pairs"] = {
            k: v for k, v in manifest["pairs"].items() if tuple(k.split("/", 1)) in pairs
        }
        manifest["rendered_from"] = str(src)
        if max_episodes is not None:
            for v in manifest["pairs"].values():
                v["requested"] = min(v.get("requested", 0), max_episodes)
        write_json(dst / MANIFEST, manifest)
    shutil.rmtree(dst / ".tmp", ignore_errors=True)
