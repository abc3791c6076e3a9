"""The demonstration file format: where files live, what they hold, and the checks that prove it.

A dataset ``DIR`` holds ``manifest.json`` and, per pair, ``DIR/<robot>/<Task>.h5`` +
``DIR/<robot>/<Task>.json``: ManiSkill's trajectory format (``RecordEpisode``) plus
motif-rl's per-step ``progress`` (T+1,) = t / T and a top-level ``"motif"`` json block
(see docs/datasets.md). Only successful episodes are stored, in generation order.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1
MANIFEST = "manifest.json"


class DemoFormatError(ValueError):
    """A demonstration file is missing, corrupt, or disagrees with its sidecar or robot."""


def pair_paths(root: str | os.PathLike, robot: str, task: str) -> tuple[Path, Path]:
    """``(h5, json)`` paths of one pair inside dataset ``root``."""
    base = Path(root) / robot / task
    return base.with_suffix(".h5"), base.with_suffix(".json")


def progress(num_steps: int) -> np.ndarray:
    """(T+1,) float32 normalised time t / T, t = 0..T."""
    if num_steps < 1:
        raise ValueError("an episode needs at least one step")
    return (np.arange(num_steps + 1, dtype=np.float64) / num_steps).astype(np.float32)


def publish(tmp: str | os.PathLike, path: Path) -> None:
    """Rename a finished temp file onto ``path`` with normal permissions (mkstemp makes 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def atomic_write_json(path: Path, data: dict) -> None:
    """Write json to a temp file next to ``path``, then rename it into place."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2, default=_json_default)
        publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def read_json(path: Path) -> dict:
    try:
        with open(path) as f:
            data = json.load(f)
    except FileNotFoundError:
        raise DemoFormatError(f"{path}: missing") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DemoFormatError(
            f"{path}: not valid JSON ({err}); delete it and rerun `motif-rl demos generate`"
        ) from None
    if not isinstance(data, dict):
        raise DemoFormatError(f"{path}: expected a JSON object at the top level")
    return data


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

    @property
    def success_rate(self) -> float:
        return self.successes / self.attempts if self.attempts else float("nan")


def validate_pair(
    root: str | os.PathLike, robot: str, task: str, *, full: bool = True
) -> PairSummary:
    """Check one pair's files against each other and against the robot; raise :class:`DemoFormatError`.

    ``full=False`` only checks the json and the h5's group names (fast, used when resuming).
    """
    import h5py

    from motif_rl.embodiment import get_embodiment
    from motif_rl.envs.spec import load_pair_spec

    h5_path, json_path = pair_paths(root, robot, task)
    where = f"pair {robot}/{task}"
    meta = read_json(json_path)
    motif = meta.get("motif")
    if not isinstance(motif, dict):
        raise DemoFormatError(
            f"{json_path} ({where}): no 'motif' block; not written by motif-rl demos"
        )
    if motif.get("format_version") != FORMAT_VERSION:
        raise DemoFormatError(
            f"{json_path} ({where}): format_version {motif.get('format_version')!r}, expected {FORMAT_VERSION}"
        )
    if (motif.get("robot"), motif.get("task")) != (robot, task):
        raise DemoFormatError(
            f"{json_path}: holds {motif.get('robot')}/{motif.get('task')}, but its path says {robot}/{task}"
        )
    spec, pair = get_embodiment(robot), load_pair_spec(robot, task)
    env_id = (meta.get("env_info") or {}).get("env_id")
    if env_id != pair.gym_id:
        raise DemoFormatError(f"{json_path} ({where}): env_id {env_id!r}, expected {pair.gym_id!r}")
    modes = {
        motif.get("control_mode"),
        (meta["env_info"].get("env_kwargs") or {}).get("control_mode"),
    }
    modes |= {ep.get("control_mode") for ep in meta.get("episodes", [])}
    if modes != {spec.control_mode}:
        raise DemoFormatError(
            f"{json_path} ({where}): control mode {sorted(map(str, modes))} does not match the {robot} "
            f"embodiment spec ({spec.control_mode!r}); regenerate the pair"
        )
    episodes = meta.get("episodes")
    if not episodes:
        raise DemoFormatError(f"{json_path} ({where}): zero successful episodes")
    for k, ep in enumerate(episodes):
        if ep.get("episode_id") != k or not ep.get("success"):
            raise DemoFormatError(
                f"{json_path} ({where}): episode {k} has id {ep.get('episode_id')!r} / success {ep.get('success')!r}"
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
    )
    if not h5_path.exists():
        raise DemoFormatError(
            f"{h5_path} ({where}): missing, but {json_path.name} lists {len(episodes)} episodes"
        )
    summary.h5_bytes = h5_path.stat().st_size
    try:
        with h5py.File(h5_path, "r") as f:
            names = set(f.keys())
            expected = {f"traj_{k}" for k in range(len(episodes))}
            if names != expected:
                raise DemoFormatError(
                    f"{h5_path} ({where}): h5 holds {len(names)} trajectories, {json_path.name} lists "
                    f"{len(episodes)} (json/h5 mismatch); delete both and rerun `motif-rl demos generate`"
                )
            if full:
                for k, ep in enumerate(episodes):
                    _check_traj(f[f"traj_{k}"], ep, spec, f"{h5_path} ({where}) traj_{k}")
    except OSError as err:
        raise DemoFormatError(
            f"{h5_path} ({where}): unreadable or truncated HDF5 ({err}); delete it and rerun"
        ) from None
    except KeyError as err:
        raise DemoFormatError(f"{h5_path} ({where}): missing dataset {err}") from None
    return summary


def _check_traj(group, episode: dict, spec, where: str) -> None:
    actions = group["actions"]
    steps = int(episode["elapsed_steps"])
    if actions.shape != (steps, spec.action_dim):
        raise DemoFormatError(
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
            raise DemoFormatError(f"{where}: {key} {group[key].shape}, expected {shape}")
    if group["obs/extra/motif_task_state"].shape[::2] != (steps + 1, 7):
        raise DemoFormatError(
            f"{where}: obs/extra/motif_task_state {group['obs/extra/motif_task_state'].shape}"
        )
    if "env_states" not in group:
        raise DemoFormatError(f"{where}: no env_states")
    if not bool(group["success"][-1]):
        raise DemoFormatError(f"{where}: last step is not a success")
    if not np.allclose(group["progress"][()], progress(steps)):
        raise DemoFormatError(f"{where}: progress is not t / T")
    if not np.isfinite(actions[()]).all():
        raise DemoFormatError(f"{where}: non-finite actions")
