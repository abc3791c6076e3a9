"""Generate a demonstration dataset for many pairs over worker processes.

One task per pair: each worker process records whole pairs (``record_pair``) and sends
``(pair, successes, attempts)`` messages to the parent, which draws one progress bar
per pair. Rerunning on the same directory fills in what is missing.

One generation at a time per directory: ``generate`` holds ``<out>/.lock`` (a second one waits,
saying so, then finds the pairs done). Workers stop themselves when the parent dies (a
watchdog thread polls the parent pid), so a killed command leaves no process writing.
"""

from __future__ import annotations

import contextlib
import errno
import multiprocessing as mp
import os
import queue as queue_lib
import shlex
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from motif_rl.data.trajectory_check import validate_pair
from motif_rl.data.trajectory_file import (
    MANIFEST,
    DataFormatError,
    pair_paths,
    read_json,
    write_json,
)
from motif_rl.demos.record import (
    MIN_FREE_BYTES,
    PairGenerationError,
    check_free_space,
    check_hold_steps,
    record_pair,
)
from motif_rl.io import folder_lock, output_folder

_QUEUE = None  # the worker's progress queue (set by the pool initializer)


@dataclass
class GenerateConfig:
    """What ``motif-rl demos generate`` makes."""

    # Dataset directory (created if missing; an existing one is extended).
    out: Path
    # Robots and tasks (all pairs of the two lists are generated).
    robots: list[str]
    tasks: list[str]
    # Successful demonstrations wanted per pair.
    num: int = 50
    # Base seed: attempt i of every pair uses seed demo_seed(seed, i).
    seed: int = 0
    # Worker processes (each records one pair at a time).
    workers: int = 1
    # Give up on a pair after this many attempts (default 3 * num + 10).
    max_attempts: int | None = None
    # Rewrite a pair's files after this many new successes (resume granularity).
    commit_every: int = 10
    # Steps recorded after each episode's first success with the expert's last targets held
    # (arm joints and gripper), so demos show the solved state kept; 0 = end at the success.
    # One value per dataset: extending files made with another one is refused.
    hold_steps: int = 0
    # Draw one progress bar per pair (off: no bars, e.g. `motif-rl run --no-progress`).
    progress: bool = True
    # The command line that made the dataset (for the manifest).
    command: str = field(default_factory=lambda: shlex.join(["motif-rl", *sys.argv[1:]]))

    def __post_init__(self) -> None:
        from motif_rl.embodiment import get_embodiment
        from motif_rl.envs.spec import list_tasks

        self.out = Path(self.out)
        for r in self.robots:
            get_embodiment(r)
        for t in self.tasks:
            if t not in list_tasks():
                raise KeyError(f"unknown task {t!r}; available tasks: {', '.join(list_tasks())}")
        if self.num < 1:
            raise ValueError(f"--num must be >= 1, got {self.num}")
        if self.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {self.workers}")
        if self.commit_every < 1:
            raise ValueError("commit_every must be >= 1")
        if self.hold_steps < 0:
            raise ValueError(f"--hold-steps must be >= 0, got {self.hold_steps}")


def exit_with_parent(parent: int, poll_s: float = 1.0) -> None:
    """Daemon thread: end this worker (at once, exit code 1) when process ``parent`` is gone,
    e.g. killed with SIGKILL, instead of writing on as an orphan."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _init_worker(queue, parent: int | None = None) -> None:
    global _QUEUE
    _QUEUE = queue
    if parent is not None:
        exit_with_parent(parent)
    import torch

    torch.set_num_threads(1)


def _run_pair(cfg: GenerateConfig, robot: str, task: str, update=None) -> tuple[str, str, str]:
    """Record one pair; returns (robot, task, error message or "").

    Progress goes to ``update(robot, task, successes, attempts)`` in-process, else to the
    worker's queue.
    """

    def report(successes: int, attempts: int) -> None:
        if update is not None:
            update(robot, task, successes, attempts)
        elif _QUEUE is not None:
            _QUEUE.put((robot, task, successes, attempts))

    try:
        record_pair(
            cfg.out,
            robot,
            task,
            cfg.num,
            cfg.seed,
            cfg.max_attempts,
            cfg.commit_every,
            report,
            hold_steps=cfg.hold_steps,
        )
    except (PairGenerationError, DataFormatError) as err:
        return robot, task, str(err)
    except OSError as err:
        if err.errno == errno.ENOSPC:
            return (
                robot,
                task,
                (
                    f"pair {robot}/{task}: the disk of {cfg.out} is full; free some space and "
                    "rerun the same command (committed demos are kept)"
                ),
            )
        return robot, task, f"pair {robot}/{task}: {type(err).__name__}: {err}"
    except Exception as err:  # a crash in one pair must not hide the others' results
        return robot, task, f"pair {robot}/{task}: {type(err).__name__}: {err}"
    return robot, task, ""


def generate(cfg: GenerateConfig) -> dict[tuple[str, str], str]:
    """Generate every pair of ``cfg`` (holding ``cfg.out/.lock``; a second call waits).

    Returns ``{(robot, task): error}`` for the pairs that fell short. Raises
    :class:`~motif_rl.io.OutputPathError` for an ``out`` that is a file and
    :class:`PairGenerationError` when its disk is (nearly) full or its manifest records
    another ``hold_steps`` (nothing is written then).
    """
    out = output_folder(cfg.out)
    check_free_space(out, MIN_FREE_BYTES, "demos generate")
    with folder_lock(out / ".lock", f"demo generation in {out}", prefix="[demos]"):
        manifest = out / MANIFEST
        if manifest.exists():
            check_hold_steps(
                int(read_json(manifest).get("hold_steps", 0)), cfg.hold_steps, f"dataset {out}"
            )
        return _generate(cfg)


def _generate(cfg: GenerateConfig) -> dict[tuple[str, str], str]:
    from motif_rl.progress import progress_bar

    pairs = [(r, t) for r in cfg.robots for t in cfg.tasks]
    bars = {
        p: progress_bar(
            total=cfg.num,
            desc=f"{p[0]}/{p[1]}",
            position=i,
            leave=True,
            dynamic_ncols=True,
            unit="demo",
            disable=not cfg.progress,
        )
        for i, p in enumerate(pairs)
    }

    started: set[tuple[str, str]] = set()

    def update(robot, task, successes, attempts) -> None:
        bar = bars[(robot, task)]
        if (robot, task) not in started:  # restart the bar's clock when its pair starts
            started.add((robot, task))
            bar.reset(total=cfg.num)
        bar.n = min(successes, cfg.num)
        bar.set_postfix_str(
            f"attempts={attempts} success={successes / max(attempts, 1):.0%}", refresh=False
        )
        bar.refresh()

    errors: dict[tuple[str, str], str] = {}
    if cfg.workers == 1:
        for robot, task in pairs:
            _, _, err = _run_pair(cfg, robot, task, update)
            if err:
                errors[(robot, task)] = err
            write_manifest(cfg)
    else:
        ctx = mp.get_context("spawn")  # SAPIEN/mplib state must not be forked
        q = ctx.Queue()
        with ProcessPoolExecutor(
            cfg.workers, mp_context=ctx, initializer=_init_worker, initargs=(q, os.getpid())
        ) as pool:
            futures = [pool.submit(_run_pair, cfg, r, t) for r, t in pairs]
            pending = set(futures)
            while pending:
                with contextlib.suppress(queue_lib.Empty):
                    update(*q.get(timeout=0.5))
                for fut in [f for f in pending if f.done()]:
                    pending.discard(fut)
                    robot, task, err = fut.result()
                    if err:
                        errors[(robot, task)] = err
                    write_manifest(cfg)
            while True:
                try:
                    update(*q.get_nowait())
                except queue_lib.Empty:
                    break
    for bar in bars.values():
        bar.close()
    write_manifest(cfg)
    return errors


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in ("mani-skill", "sapien", "mplib", "numpy", "motif-rl"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def write_manifest(cfg: GenerateConfig) -> dict:
    """Rewrite ``manifest.json`` from the pair files now in ``cfg.out`` (atomic)."""
    path = cfg.out / MANIFEST
    old = read_json(path) if path.exists() else {}
    pairs = {}
    for robot in cfg.robots:
        for task in cfg.tasks:
            _, json_path = pair_paths(cfg.out, robot, task)
            entry: dict = {"requested": cfg.num, "episodes": 0}
            if json_path.exists():
                try:
                    s = validate_pair(cfg.out, robot, task, full=False)
                    entry.update(
                        episodes=s.episodes,
                        attempts=s.attempts,
                        expert_success_rate=round(s.success_rate, 4),
                        generation_s=round(s.generation_s, 1),
                        seeds=s.seeds,
                    )
                except DataFormatError as err:
                    entry["error"] = str(err)
            pairs[f"{robot}/{task}"] = entry
    robots = sorted(
        set(old.get("robots", [])) | set(cfg.robots), key=(old.get("robots", []) + cfg.robots).index
    )
    tasks = sorted(
        set(old.get("tasks", [])) | set(cfg.tasks), key=(old.get("tasks", []) + cfg.tasks).index
    )
    merged_pairs = {**old.get("pairs", {}), **pairs}
    commands = [c for c in old.get("commands", []) if c != cfg.command] + [cfg.command]
    manifest = {
        "format_version": 1,
        "robots": robots,
        "tasks": tasks,
        "num_per_pair": max(cfg.num, int(old.get("num_per_pair", 0))),
        "base_seed": cfg.seed,
        "hold_steps": cfg.hold_steps,
        "seed_rule": (
            "attempt i of a pair uses seed base_seed + i (motif_rl.seeds.demo_seed); "
            "evaluation seeds are >= 1000000"
        ),
        "pairs": merged_pairs,
        "versions": _versions(),
        "commands": commands,
        "updated": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "host_cpus": os.cpu_count(),
    }
    write_json(path, manifest)
    return manifest
