"""Record expert demonstrations of one (robot, task) pair with ManiSkill's ``RecordEpisode``.

The recorder writes every kept episode to a scratch file; every ``commit_every``
successes the pair's dataset files are rewritten as (episodes already there) + (new
ones), each to a temp name and then renamed, h5 first and json last. The json is the
commit record (it holds the h5's sha256; every dataset carries a fletcher32 checksum): a
killed run leaves the last committed files, and a rerun continues from the attempt after
the last committed one (same seeds as an uninterrupted run).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from motif_rl.data.trajectory_check import validate_pair
from motif_rl.data.trajectory_file import (
    FORMAT_VERSION,
    DataFormatError,
    copy_checksummed,
    pair_paths,
    progress,
    read_json,
    seal,
    write_json,
)
from motif_rl.io import atomic_output
from motif_rl.seeds import demo_seed

# Free disk space below which recording stops with an error (HDF5 crashes on a full disk).
MIN_FREE_BYTES = 64 * 2**20
ProgressFn = Callable[[int, int], None]  # (successes so far, attempts so far)


class PairGenerationError(RuntimeError):
    """A pair ended with fewer demonstrations than asked for (e.g. zero successes)."""


@dataclass
class PairState:
    """What the pair's committed files say about its generation so far."""

    # Stored successful episodes.
    episodes: int = 0
    # Expert attempts made so far (the next attempt's index).
    attempts: int = 0
    # Base seed the attempts were drawn with.
    base_seed: int = 0
    # Seconds spent generating so far.
    seconds: float = 0.0
    # Failure reasons and how often they happened.
    failures: dict | None = None
    # Steps recorded after each episode's first success, holding its targets (--hold-steps).
    hold_steps: int = 0
    # Stored episodes recorded without the hold: their success did not survive it, so the
    # same seed was run again ending at the first success (each episode's ``held_steps``).
    unheld: int = 0


def check_hold_steps(recorded: int, asked: int, what: str) -> None:
    """PairGenerationError when files made with ``recorded`` hold steps would be extended with
    ``asked``: one dataset holds one setting (files without one count as 0)."""
    if recorded != asked:
        raise PairGenerationError(
            f"{what} was generated with --hold-steps {recorded}, this run uses --hold-steps "
            f"{asked}; generate into a new --out directory (recipes: a new data.dataset_dir)"
        )


def committed_state(
    root: Path, robot: str, task: str, base_seed: int, hold_steps: int = 0
) -> PairState:
    """State of the pair's files; a fresh state if there are none or they are inconsistent.
    :class:`PairGenerationError` (files untouched) if they were made with another seed or
    ``hold_steps``."""
    h5_path, json_path = pair_paths(root, robot, task)
    fresh = PairState(base_seed=base_seed, failures={}, hold_steps=hold_steps)
    if not json_path.exists():
        return fresh
    try:
        validate_pair(root, robot, task, full=False)
    except DataFormatError as err:
        print(f"[demos] {robot}/{task}: discarding inconsistent files ({err})", flush=True)
        for p in (h5_path, json_path):
            p.unlink(missing_ok=True)
        return fresh
    gen = read_json(json_path)["motif"]["generation"]
    if int(gen["base_seed"]) != base_seed:
        raise PairGenerationError(
            f"{json_path} was generated with --seed {gen['base_seed']}, this run uses --seed "
            f"{base_seed}; use the same seed to extend it, or a new --out directory"
        )
    check_hold_steps(int(gen.get("hold_steps", 0)), hold_steps, str(json_path))
    return PairState(
        episodes=len(read_json(json_path)["episodes"]),
        attempts=int(gen["attempts"]),
        base_seed=base_seed,
        seconds=float(gen.get("seconds", 0.0)),
        failures=dict(gen.get("failures", {})),
        hold_steps=hold_steps,
        unheld=int(gen.get("unheld_episodes", 0)),
    )


def check_free_space(root: Path, need_bytes: int, what: str) -> None:
    """PairGenerationError (a clear message) when ``root``'s disk has less than ``need_bytes``
    free: HDF5 ends in a crash, not an error, on a full disk."""
    free = shutil.disk_usage(root).free
    if free < need_bytes:
        raise PairGenerationError(
            f"{what}: only {free / 2**20:.0f} MB free on the disk of {root}, about "
            f"{need_bytes / 2**20:.0f} MB needed; free some space and rerun the same command "
            "(committed demos are kept)"
        )


def _commit(
    root: Path,
    robot: str,
    task: str,
    recorder,
    new_ids: list[int],
    state: PairState,
    requested: int = 0,
    held: dict[int, int] | None = None,
) -> None:
    """Rewrite the pair's files as old episodes + the recorder's episodes ``new_ids``
    (``held``: recorder episode id -> steps held after its first success, stored per episode
    as ``held_steps`` when the pair holds)."""
    import h5py

    from motif_rl.embodiment import get_embodiment
    from motif_rl.envs.spec import load_pair_spec

    h5_path, json_path = pair_paths(root, robot, task)
    old = read_json(json_path) if json_path.exists() else None
    episodes = list(old["episodes"]) if old else []
    recorder._h5_file.flush()
    rec_json = recorder._json_data
    rec_eps = {ep["episode_id"]: ep for ep in rec_json["episodes"]}
    size = h5_path.stat().st_size if h5_path.exists() else 0
    scratch = Path(recorder._h5_file.filename).stat().st_size
    check_free_space(root, 2 * (size + scratch) + 64 * 2**20, f"pair {robot}/{task}")
    with atomic_output(h5_path) as tmp_h5:
        with h5py.File(tmp_h5, "w") as dst:
            if old:
                with h5py.File(h5_path, "r") as src:
                    for k in range(len(episodes)):
                        copy_checksummed(src[f"traj_{k}"], dst, f"traj_{k}")
            for rid in new_ids:
                k = len(episodes)
                copy_checksummed(recorder._h5_file[f"traj_{rid}"], dst, f"traj_{k}")
                ep = dict(rec_eps[rid], episode_id=k)
                if state.hold_steps:
                    ep["held_steps"] = int((held or {}).get(rid, 0))
                dst[f"traj_{k}"].create_dataset(
                    "progress", data=progress(int(ep["elapsed_steps"])), fletcher32=True
                )
                episodes.append(ep)
        sealed = seal({"motif": {}}, tmp_h5)["motif"]
    spec, pair = get_embodiment(robot), load_pair_spec(robot, task)
    meta = {k: v for k, v in rec_json.items() if k != "episodes"}
    meta["episodes"] = episodes
    meta["motif"] = {
        "format_version": FORMAT_VERSION,
        "robot": robot,
        "task": task,
        "instruction": pair.instruction,
        "control_mode": spec.control_mode,
        "obs": "state",
        **sealed,
        "generation": {
            "requested": requested,
            "base_seed": state.base_seed,
            "attempts": state.attempts,
            "successes": len(episodes),
            "seconds": round(state.seconds, 2),
            "failures": state.failures,
            "hold_steps": state.hold_steps,
            "unheld_episodes": state.unheld,
        },
    }
    write_json(json_path, meta)


def record_pair(
    root: str | os.PathLike,
    robot: str,
    task: str,
    num: int,
    base_seed: int = 0,
    max_attempts: int | None = None,
    commit_every: int = 10,
    on_progress: ProgressFn | None = None,
    min_steps: int = 10,
    hold_steps: int = 0,
) -> PairState:
    """Generate demos of ``robot``/``task`` until ``root`` holds ``num`` (resumes existing files).

    Attempt ``i`` uses seed ``demo_seed(base_seed, i)``. ``max_attempts`` (default
    ``3 * num + 10``) bounds the total attempts; ending short raises
    :class:`PairGenerationError` after committing what succeeded. Episodes that succeed in
    fewer than ``min_steps`` steps (a layout already solved at reset, e.g. a PickCube goal
    inside the cube) count as failed attempts: they would be empty demonstrations.
    ``hold_steps``: steps recorded after each first success with the expert's last targets
    held (``run_expert``); resuming files made with another value is refused.
    """
    from mani_skill.utils.wrappers.record import RecordEpisode

    from motif_rl.envs import make_maniskill_env
    from motif_rl.experts import LOST_WHILE_HOLDING, run_expert

    if hold_steps < 0:
        raise ValueError(f"hold_steps must be >= 0, got {hold_steps}")
    root = Path(root)
    state = committed_state(root, robot, task, base_seed, hold_steps)
    max_attempts = 3 * num + 10 if max_attempts is None else max_attempts
    if on_progress:
        on_progress(state.episodes, state.attempts)
    if state.episodes >= num:
        return state
    for stale in root.glob(f".scratch-{robot}-{task}-*"):  # left by a killed run
        shutil.rmtree(stale, ignore_errors=True)
    check_free_space(root, MIN_FREE_BYTES, f"pair {robot}/{task}")
    scratch = Path(tempfile.mkdtemp(prefix=f".scratch-{robot}-{task}-", dir=root))
    env = RecordEpisode(
        make_maniskill_env(robot, task, obs="state"),
        output_dir=str(scratch),
        trajectory_name="episodes",
        save_on_reset=False,
        save_video=False,
        source_type="motionplanning",
        source_desc="motif-rl generic two-finger mplib expert (motif_rl.experts)",
    )
    pending: list[int] = []
    held: dict[int, int] = {}  # recorder episode id -> steps held after its first success
    try:
        while state.episodes + len(pending) < num and state.attempts < max_attempts:
            if pending:  # keep HDF5 off a full disk (it crashes there); commit what succeeded
                try:
                    check_free_space(root, MIN_FREE_BYTES, f"pair {robot}/{task}")
                except PairGenerationError:
                    _commit(root, robot, task, env, pending, state, num, held)
                    state.episodes += len(pending)
                    pending = []
                    raise
            else:
                check_free_space(root, MIN_FREE_BYTES, f"pair {robot}/{task}")
            t0 = time.perf_counter()
            seed = demo_seed(base_seed, state.attempts)
            result = run_expert(env, seed=seed, hold_steps=hold_steps)
            if hold_steps and result.reason.startswith(LOST_WHILE_HOLDING):
                # the task does not stay solved with the targets held (e.g. a peg that tips
                # over): keep the layout, recorded as without the hold (the expert repeats
                # itself exactly up to its first success)
                env.flush_trajectory(save=False)
                result = run_expert(env, seed=seed, hold_steps=0)
                state.unheld += int(result.success)
            if result.success and result.steps - result.held < min_steps:  # solved at reset
                result.success, result.reason = (
                    False,
                    f"trivial episode (success within {min_steps} steps)",
                )
            env.flush_trajectory(save=result.success)
            state.attempts += 1
            state.seconds += time.perf_counter() - t0
            if result.success:
                pending.append(env._episode_id)
                held[env._episode_id] = result.held
            else:
                key = result.reason.split(" [")[0]
                state.failures[key] = state.failures.get(key, 0) + 1
            if len(pending) >= commit_every:
                _commit(root, robot, task, env, pending, state, num, held)
                state.episodes += len(pending)
                pending = []
            if on_progress:
                on_progress(state.episodes + len(pending), state.attempts)
        if pending:
            _commit(root, robot, task, env, pending, state, num, held)
            state.episodes += len(pending)
    finally:
        env.close()
        shutil.rmtree(scratch, ignore_errors=True)
    if state.episodes == 0:
        raise PairGenerationError(
            f"pair {robot}/{task}: zero successful episodes in {state.attempts} expert attempts "
            f"(seeds {demo_seed(base_seed, 0)}..{demo_seed(base_seed, state.attempts - 1)}); "
            f"failures: {state.failures}"
        )
    if state.episodes < num:
        raise PairGenerationError(
            f"pair {robot}/{task}: only {state.episodes}/{num} successful episodes in "
            f"{state.attempts} attempts (max {max_attempts}); failures: {state.failures}"
        )
    return state
