"""The demos' own check of a pair they wrote (:func:`validate_pair`), against the trajectory
format of :mod:`motif_rl.data.trajectory_file`: ``motif`` block, successful episodes only,
distinct seeds, ``progress`` and ``env_states`` present, shapes against the robot. The full
check also runs what training reads through the loader's own checks (the recorded h5 sha256,
json/h5 counts, every array's shape, finiteness and plausible range, HDF5 checksums), so
``demos inspect`` passes exactly what training accepts. Raises
:class:`~motif_rl.data.trajectory_file.DataFormatError` naming the file, the pair and the fix.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import h5py
import numpy as np

from motif_rl.data.trajectory_file import (
    FORMAT_VERSION,
    DataFormatError,
    pair_paths,
    progress,
    read_episode_arrays,
    read_json,
    read_pair_file,
)


@dataclass
class PairSummary:
    """What ``inspect`` reports for one pair (all numbers read from its files)."""

    robot: str
    task: str
    # Stored (successful) episodes.
    episodes: int
    # Episode lengths T (env steps).
    lengths: list[int] = field(default_factory=list)
    # Expert attempts during generation and how many succeeded.
    attempts: int = 0
    successes: int = 0
    # Seconds spent generating (sum over runs).
    generation_s: float = 0.0
    # Seeds of the stored episodes, in file order.
    seeds: list[int] = field(default_factory=list)
    # Size of the h5 file in bytes.
    h5_bytes: int = 0
    # Demonstrations the generating command asked for (0: not recorded).
    requested: int = 0

    @property
    def success_rate(self) -> float:
        return self.successes / self.attempts if self.attempts else float("nan")


def validate_pair(
    root: str | os.PathLike, robot: str, task: str, *, full: bool = True
) -> PairSummary:
    """Check one pair the demos wrote: its files against each other and against the robot.

    Raises :class:`DataFormatError`. ``full=False`` only checks the json and the h5's group
    names (fast, used when resuming); ``full=True`` also reads every array as training does.
    """
    from motif_rl.embodiment import get_embodiment
    from motif_rl.envs.spec import load_pair_spec

    h5_path, json_path = pair_paths(root, robot, task)
    where = f"pair {robot}/{task}"
    meta = read_json(json_path)
    motif = meta.get("motif")
    if not isinstance(motif, dict):
        raise DataFormatError(
            f"{json_path} ({where}): no 'motif' block; not written by motif-rl demos"
        )
    if motif.get("format_version") != FORMAT_VERSION:
        raise DataFormatError(
            f"{json_path} ({where}): format_version {motif.get('format_version')!r}, expected "
            f"{FORMAT_VERSION}"
        )
    if (motif.get("robot"), motif.get("task")) != (robot, task):
        raise DataFormatError(
            f"{json_path}: holds {motif.get('robot')}/{motif.get('task')}, but its path says "
            f"{robot}/{task}"
        )
    spec, pair = get_embodiment(robot), load_pair_spec(robot, task)
    env_id = (meta.get("env_info") or {}).get("env_id")
    if env_id != pair.gym_id:
        raise DataFormatError(f"{json_path} ({where}): env_id {env_id!r}, expected {pair.gym_id!r}")
    modes = {
        motif.get("control_mode"),
        (meta["env_info"].get("env_kwargs") or {}).get("control_mode"),
    }
    modes |= {ep.get("control_mode") for ep in meta.get("episodes", [])}
    if modes != {spec.control_mode}:
        raise DataFormatError(
            f"{json_path} ({where}): control mode {sorted(map(str, modes))} does not match the "
            f"{robot} embodiment spec ({spec.control_mode!r}); regenerate the pair"
        )
    episodes = meta.get("episodes")
    if not episodes:
        raise DataFormatError(f"{json_path} ({where}): zero successful episodes")
    for k, ep in enumerate(episodes):
        if ep.get("episode_id") != k or not ep.get("success"):
            raise DataFormatError(
                f"{json_path} ({where}): episode {k} has id {ep.get('episode_id')!r} / success "
                f"{ep.get('success')!r}"
            )
    gen = motif.get("generation") or {}
    summary = PairSummary(
        robot,
        task,
        len(episodes),
        lengths=[int(ep["elapsed_steps"]) for ep in episodes],
        attempts=int(gen.get("attempts", 0)),
        successes=int(gen.get("successes", 0)),
        generation_s=float(gen.get("seconds", 0.0)),
        seeds=[int(ep["episode_seed"]) for ep in episodes],
        requested=int(gen.get("requested", 0)),
    )
    seen: dict[int, int] = {}
    for k, seed in enumerate(summary.seeds):
        if seed in seen:
            raise DataFormatError(
                f"{json_path} ({where}): episodes {seen[seed]} and {k} both have seed {seed} "
                "(duplicated demos, e.g. two generations writing into one folder at once); "
                "delete the pair's .h5 and .json and rerun `motif-rl demos generate`"
            )
        seen[seed] = k
    if not h5_path.exists():
        raise DataFormatError(
            f"{h5_path} ({where}): missing, but {json_path.name} lists {len(episodes)} episodes"
        )
    summary.h5_bytes = h5_path.stat().st_size
    try:
        with h5py.File(h5_path, "r") as f:
            names = set(f.keys())
            expected = {f"traj_{k}" for k in range(len(episodes))}
            if names != expected:
                raise DataFormatError(
                    f"{h5_path} ({where}): h5 holds {len(names)} trajectories, {json_path.name} "
                    f"lists {len(episodes)} (json/h5 mismatch); delete both and rerun `motif-rl "
                    "demos generate`"
                )
            if full:
                for k, ep in enumerate(episodes):
                    _check_traj(f[f"traj_{k}"], ep, spec, f"{h5_path} ({where}) traj_{k}")
        if full:  # what the training loader reads, through its own checks
            pf = read_pair_file(h5_path)
            with h5py.File(h5_path, "r") as f:
                for ep in pf.episodes:
                    read_episode_arrays(f, pf, ep, cameras=pf.cameras)
    except OSError as err:
        raise DataFormatError(
            f"{h5_path} ({where}): unreadable or truncated HDF5 ({err}); delete it and rerun"
        ) from None
    except KeyError as err:
        raise DataFormatError(f"{h5_path} ({where}): missing dataset {err}") from None
    return summary


def _check_traj(group, episode: dict, spec, where: str) -> None:
    actions = group["actions"]
    steps = int(episode["elapsed_steps"])
    if actions.shape != (steps, spec.action_dim):
        raise DataFormatError(
            f"{where}: actions {actions.shape}, expected ({steps}, {spec.action_dim})"
        )
    expect = {
        "terminated": (steps,),
        "truncated": (steps,),
        "success": (steps,),
        "progress": (steps + 1,),
        "obs/agent/qpos": (steps + 1, spec.num_joints),
        "obs/agent/qvel": (steps + 1, spec.num_joints),
        "obs/extra/motif_tcp_pose": (steps + 1, 7),
    }
    for key, shape in expect.items():
        if group[key].shape != shape:
            raise DataFormatError(f"{where}: {key} {group[key].shape}, expected {shape}")
    if group["obs/extra/motif_task_state"].shape[::2] != (steps + 1, 7):
        raise DataFormatError(
            f"{where}: obs/extra/motif_task_state {group['obs/extra/motif_task_state'].shape}"
        )
    if "env_states" not in group:
        raise DataFormatError(f"{where}: no env_states")
    if not bool(group["success"][-1]):
        raise DataFormatError(f"{where}: last step is not a success")
    if not np.allclose(group["progress"][()], progress(steps)):
        raise DataFormatError(f"{where}: progress is not t / T")
