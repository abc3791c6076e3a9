"""Add RGB camera observations to a state-only dataset by replaying its env states.

Our own replay rather than ``mani_skill.trajectory.replay_trajectory``: it keeps every
dataset field (``progress``, the ``motif`` block) and only adds
``obs/sensor_data/<camera>/rgb`` (T+1, H, W, 3) uint8 per trajectory.

``render_pairs`` renders many pairs, one spawned worker process per pair at a time
(``workers``), the way ``motif_rl.demos.generate`` records them. Each pair's h5 is written to
a temp sibling and renamed, then its json (the commit record), so a failed or killed render
never leaves a half-written pair file.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import shutil
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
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


class RenderError(RuntimeError):
    """A pair failed to render (the message names it; ``__cause__`` is the original error)."""


def render_pair(
    src: Path,
    dst: Path,
    robot: str,
    task: str,
    max_episodes: int | None = None,
    progress: bool = True,
) -> int:
    """Write ``dst``'s copy of one pair with RGB observations; returns the episodes rendered.

    progress: draw a per-episode progress bar.
    """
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
            for k in progress_bar(
                range(count), desc=f"render {robot}/{task}", unit="ep", disable=not progress
            ):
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


def _check_workers(workers: int) -> None:
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")


def _init_worker(parent: int) -> None:
    # lavapipe otherwise starts one rasteriser thread per core in every worker process
    os.environ.setdefault("LP_NUM_THREADS", "1")
    from motif_rl.demos.generate import exit_with_parent

    exit_with_parent(parent)
    import torch

    torch.set_num_threads(1)


def _render_timed(
    src: Path, dst: Path, robot: str, task: str, max_episodes: int | None
) -> tuple[int, float]:
    """``render_pair`` without its bar, in a worker: (episodes rendered, seconds)."""
    t0 = time.perf_counter()
    count = render_pair(src, dst, robot, task, max_episodes, progress=False)
    return count, time.perf_counter() - t0


def _failure(pair: tuple[str, str], err: BaseException) -> str:
    return f"{pair[0]}/{pair[1]}: {type(err).__name__}: {err}"


def render_pairs(
    src: str | Path,
    dst: str | Path,
    jobs: list[tuple[str, str, int | None]],
    workers: int = 1,
    *,
    prefix: str = "[demos]",
) -> dict[tuple[str, str], int]:
    """Render each ``(robot, task, max_episodes)`` of ``jobs`` from ``src`` into ``dst``.

    Returns ``{(robot, task): episodes rendered}``. ``workers == 1`` (or a single job) renders
    in this process with a per-episode bar; otherwise ``min(workers, len(jobs))`` spawned
    processes render one pair each at a time and a line per finished pair is printed
    (``<prefix> render robot/task: N episodes (S s)``). A failing pair raises
    :class:`RenderError` naming it: sequentially at once; in processes after the pairs already
    rendering finish (their files are kept), the ones not started being cancelled.
    """
    _check_workers(workers)
    src, dst = Path(src), Path(dst)
    pairs = [(r, t) for r, t, _ in jobs]
    if len(set(pairs)) != len(pairs):
        raise ValueError(f"render_pairs: a pair is listed twice in {pairs}")
    done: dict[tuple[str, str], int] = {}
    n = min(workers, len(jobs))
    if n <= 1:
        for robot, task, max_episodes in jobs:
            try:
                done[(robot, task)] = render_pair(src, dst, robot, task, max_episodes)
            except Exception as err:
                raise RenderError(f"render failed for {_failure((robot, task), err)}") from err
        return done
    print(f"{prefix} rendering {len(jobs)} pairs in {n} processes", flush=True)
    errors: dict[tuple[str, str], BaseException] = {}
    cancelled = 0
    ctx = mp.get_context("spawn")  # SAPIEN/Vulkan state must not be forked
    with ProcessPoolExecutor(
        n, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(),)
    ) as pool:
        futures = {pool.submit(_render_timed, src, dst, r, t, m): (r, t) for r, t, m in jobs}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                pair = futures[fut]
                try:
                    count, seconds = fut.result()
                except Exception as err:  # raised in the worker, or the worker died
                    errors[pair] = err
                    stopped = {f for f in pending if f.cancel()}  # not started: drop them
                    cancelled += len(stopped)
                    pending -= stopped
                    continue
                done[pair] = count
                print(
                    f"{prefix} render {pair[0]}/{pair[1]}: {count} episodes ({seconds:.0f} s)",
                    flush=True,
                )
    if errors:
        first = next(iter(errors.values()))
        raise RenderError(
            f"render failed for {'; '.join(_failure(p, e) for p, e in errors.items())} "
            f"(other pairs rendered and kept: {len(done)}, not started: {cancelled}; rerun to "
            "render the rest)"
        ) from first
    return done


def render_dataset(
    src, dst, robots=None, tasks=None, max_episodes: int | None = None, workers: int = 1
) -> None:
    """Render every selected pair of dataset ``src`` into the new dataset ``dst`` (``workers``
    processes, one pair each at a time: ``render_pairs``)."""
    _check_workers(workers)
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise FileExistsError(
            "render writes a new dataset: --out must differ from the source directory"
        )
    output_folder(dst)
    with folder_lock(dst / ".lock", f"rendering into {dst}", prefix="[demos]"):
        _render_into(src, dst, robots, tasks, max_episodes, workers)


def _render_into(
    src: Path, dst: Path, robots, tasks, max_episodes: int | None, workers: int
) -> None:
    pairs = [
        (r, t)
        for r, t in dataset_pairs(src)
        if (robots is None or r in robots) and (tasks is None or t in tasks)
    ]
    if not pairs:
        raise KeyError(f"{src}: no pairs match robots={robots} tasks={tasks}")
    render_pairs(src, dst, [(r, t, max_episodes) for r, t in pairs], workers)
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
