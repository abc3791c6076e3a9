"""The trajectory format of a demonstration dataset, its reader and its checks.

A dataset ``DIR`` holds ``manifest.json`` and, per pair, ``DIR/<robot>/<Task>.h5`` +
``DIR/<robot>/<Task>.json`` (docs/data.md, docs/datasets.md): ManiSkill's ``RecordEpisode``
output on a motif-rl variant env, obs mode ``state_dict``, control mode = the robot's
``pd_joint_pos``. Per kept episode the h5 holds a group ``traj_<episode_id>`` with
``actions`` (T, A), ``terminated``/``truncated``/``success`` (T,), ``obs/agent/qpos`` and
``qvel`` (T+1, J), ``obs/extra/motif_tcp_pose`` (T+1, 7), ``obs/extra/motif_task_state``
(T+1, E, 7), ``progress`` (T+1,) = t / T (optional when read) and optional
``obs/sensor_data/<cam>/rgb`` (T+1, H, W, 3). The json sidecar lists the episodes in file
(= generation) order and a top-level ``"motif"`` block (format version, robot, task, ...).

Two checks, both raising :class:`DataFormatError` naming the file, the pair and the fix:

- :func:`read_pair_file` / :func:`read_episode_arrays`: what the data loader reads; any
  ``RecordEpisode`` file of a variant env passes (the ``motif`` block is optional).
- :func:`motif_rl.data.trajectory_check.validate_pair`: the demos' own check of a pair they
  wrote (``motif`` block, successful episodes only, ``progress`` and ``env_states`` present),
  which runs the two above on every episode (the one validator ``inspect`` and training share).

Integrity: writers copy episodes with :func:`copy_checksummed` (HDF5 ``fletcher32`` on every
dataset: h5py refuses to read a damaged chunk) and :func:`seal` the json with the h5 file's
sha256 (``motif.h5_sha256``), which :func:`read_pair_file` checks. Files without either (other
tools, older motif-rl) are still read.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from motif_rl.io import atomic_write_json

FORMAT_VERSION = 1
MANIFEST = "manifest.json"
# ManiSkill camera uids that motif-rl reads as RGB observations, and the key each becomes.
CAMERAS = {"base_camera": "rgb_base", "wrist_camera": "rgb_wrist"}
# Sanity bounds on what training reads (a value outside is garbage, not a demonstration):
# joint positions and pd_joint_pos targets (rad or m) stay within one turn plus a margin, joint
# speeds below this many rad/s, positions (base frame, m) within the robot's workspace box grown
# by these margins.
JOINT_LIMIT = 2 * math.pi + 0.5
JOINT_SPEED_LIMIT = 200.0
TCP_MARGIN_M = 1.0
OBJECT_MARGIN_M = 2.0
H5_SHA256 = "h5_sha256"
_GYM_ID = re.compile(r"^Motif-(?P<task>[A-Za-z0-9]+)-(?P<robot>[A-Za-z0-9_]+)-v\d+$")


class DataFormatError(ValueError):
    """A trajectory file is missing, corrupt, or does not follow the trajectory format."""


def pair_paths(root: str | os.PathLike, robot: str, task: str) -> tuple[Path, Path]:
    """``(h5, json)`` paths of one pair inside dataset ``root``."""
    base = Path(root) / robot / task
    return base.with_suffix(".h5"), base.with_suffix(".json")


def progress(num_steps: int) -> np.ndarray:
    """(T+1,) float32 normalised time t / T, t = 0..T."""
    if num_steps < 1:
        raise ValueError("an episode needs at least one step")
    return (np.arange(num_steps + 1, dtype=np.float64) / num_steps).astype(np.float32)


def read_json(path: Path) -> dict:
    """A json object (sidecar or manifest); :class:`DataFormatError` if missing or corrupt."""
    try:
        with open(path) as f:
            data = json.load(f)
    except FileNotFoundError:
        raise DataFormatError(f"{path}: missing") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DataFormatError(
            f"{path}: not valid JSON ({err}); delete it and rerun `motif-rl demos generate`"
        ) from None
    if not isinstance(data, dict):
        raise DataFormatError(f"{path}: expected a JSON object at the top level")
    return data


def write_json(path: Path, data: dict) -> None:
    """Write a sidecar or manifest atomically: indent 2, no final newline, numpy values as JSON."""
    atomic_write_json(path, data, indent=2, newline=False, default=_json_default)


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


@dataclass(frozen=True)
class EpisodeInfo:
    """One stored episode, as the json sidecar lists it."""

    # Position in the file (0 = first generated episode): the few-shot split keeps the first K.
    index_in_file: int
    # ManiSkill's ``episode_id`` (the h5 group is ``traj_<episode_id>``).
    episode_id: int
    # Seed the episode was reset with (``episode_seed`` or ``reset_kwargs.seed``; -1 if absent).
    seed: int
    # Number of actions T (the episode holds T + 1 observations).
    num_steps: int

    @property
    def group(self) -> str:
        return f"traj_{self.episode_id}"


@dataclass(frozen=True)
class PairFile:
    """Metadata of one pair's trajectory file (no arrays are read)."""

    robot: str
    task: str
    instruction: str
    control_mode: str
    h5_path: Path
    json_path: Path
    episodes: tuple[EpisodeInfo, ...]
    # Cameras with RGB in the file (ManiSkill uids; empty for state-only files).
    cameras: tuple[str, ...]

    @property
    def pair(self) -> str:
        return f"{self.robot}/{self.task}"

    def fingerprint(self) -> dict:
        """What the on-disk cache is keyed by: h5 size + mtime, sha256 of the json sidecar."""
        st = self.h5_path.stat()
        digest = hashlib.sha256(self.json_path.read_bytes()).hexdigest()
        return {
            "h5": str(self.h5_path.resolve()),
            "size": st.st_size,
            "mtime_ns": st.st_mtime_ns,
            "json_sha256": digest,
        }


def file_sha256(path: str | os.PathLike) -> str:
    """sha256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def seal(meta: dict, h5_path: str | os.PathLike) -> dict:
    """Record the finished h5 file's sha256 and size in ``meta["motif"]`` (the json sidecar is
    written after the h5, so it vouches for the h5 it was committed with)."""
    motif = meta.setdefault("motif", {})
    motif[H5_SHA256] = file_sha256(h5_path)
    motif["h5_bytes"] = os.path.getsize(h5_path)
    return meta


def verify_seal(meta: dict, h5_path: Path, where: str) -> None:
    """DataFormatError when the h5 differs from the sha256 its json recorded (if it recorded
    one)."""
    want = (meta.get("motif") or {}).get(H5_SHA256)
    if not want:
        return
    size = (meta.get("motif") or {}).get("h5_bytes")
    got_size = h5_path.stat().st_size
    if (size is not None and got_size != size) or file_sha256(h5_path) != want:
        raise DataFormatError(
            f"{h5_path} ({where}): its bytes differ from the sha256 that "
            f"{h5_path.with_suffix('.json').name} recorded when it was written ({got_size} bytes"
            f"{f', recorded {size}' if size is not None else ''}): the file is corrupt or was "
            "changed afterwards; delete both files and rerun `motif-rl demos generate` (or "
            "restore them)"
        )


def copy_checksummed(src, dst_parent, name: str) -> None:
    """Copy the h5 group or dataset ``src`` to ``dst_parent[name]``, every dataset with HDF5's
    fletcher32 checksum (scalar and empty datasets, which cannot be chunked, are copied as is)."""
    if isinstance(src, h5py.Group):
        group = dst_parent.create_group(name)
        group.attrs.update(src.attrs)
        for key, item in src.items():
            copy_checksummed(item, group, key)
        return
    if src.shape == () or src.size == 0 or src.dtype.kind in "OV":
        dst_parent.copy(src, dst_parent, name=name)
        return
    dst = dst_parent.create_dataset(
        name,
        data=src[()],
        dtype=src.dtype,
        fletcher32=True,
        compression=src.compression,
        compression_opts=src.compression_opts,
    )
    dst.attrs.update(src.attrs)


def _visible(path: Path, root: Path) -> bool:
    """Not inside a hidden folder (``.scratch-*`` of a running or killed generation, temp
    folders): those are never pairs."""
    return not any(part.startswith(".") for part in path.relative_to(root).parts)


def find_pair_files(dataset_dir: str | Path) -> list[Path]:
    """All ``<robot>/<Task>.h5`` files under ``dataset_dir``, sorted (hidden folders skipped)."""
    root = Path(dataset_dir)
    if not root.is_dir():
        raise DataFormatError(
            f"dataset directory {root} does not exist; generate demos with `motif-rl demos "
            "generate` or point at a folder of <robot>/<Task>.h5 files"
        )
    files = sorted(p for p in root.glob("*/*.h5") if _visible(p, root))
    if not files:
        raise DataFormatError(f"{root} holds no <robot>/<Task>.h5 trajectory files")
    return files


def _read_sidecar(path: Path) -> dict:
    """The json sidecar of a ``<Task>.h5``, which must hold an ``episodes`` list."""
    if not path.exists():
        raise DataFormatError(
            f"{path} is missing: every <Task>.h5 needs its ManiSkill json sidecar next to it"
        )
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DataFormatError(
            f"{path}: not valid JSON ({err}); the file is corrupt or truncated - regenerate it"
        ) from None
    if not isinstance(data, dict) or not isinstance(data.get("episodes"), list):
        raise DataFormatError(f"{path}: expected ManiSkill's sidecar with an 'episodes' list")
    return data


def _identify(meta: dict, h5_path: Path) -> tuple[str, str, str]:
    """(robot, task, instruction) from the ``motif`` block, else the variant's gym id."""
    motif = meta.get("motif")
    if isinstance(motif, dict) and motif.get("robot") and motif.get("task"):
        version = motif.get("format_version", FORMAT_VERSION)
        if version != FORMAT_VERSION:
            raise DataFormatError(
                f"{h5_path}: motif format_version {version}, this motif-rl reads version "
                f"{FORMAT_VERSION}"
            )
        return str(motif["robot"]), str(motif["task"]), str(motif.get("instruction", ""))
    env_id = str((meta.get("env_info") or {}).get("env_id", ""))
    match = _GYM_ID.match(env_id)
    if match:
        return match["robot"], match["task"], ""
    raise DataFormatError(
        f"{h5_path}: cannot tell which robot/task it holds (no 'motif' block in the json and "
        f"env_id {env_id!r} is not a motif-rl variant 'Motif-<Task>-<robot>-v1'); record demos on "
        'make_maniskill_env(robot, task) or add {"motif": {"robot": ..., "task": ...}} to the json'
    )


def read_pair_file(h5_path: str | Path, *, check_h5: bool = True) -> PairFile:
    """Read and check one pair's metadata: json sidecar, control modes and (``check_h5``) the h5
    file's recorded sha256, its groups against the json's list (none missing, none unlisted),
    episode lengths and cameras. ``check_h5=False`` reads the json only (cache look-up)."""
    from motif_rl.embodiment import get_embodiment
    from motif_rl.envs.spec import list_tasks, load_pair_spec

    h5_path = Path(h5_path)
    json_path = h5_path.with_suffix(".json")
    meta = _read_sidecar(json_path)
    robot, task, instruction = _identify(meta, h5_path)
    pair = f"{robot}/{task}"
    try:
        spec = get_embodiment(robot)
    except KeyError as err:
        raise DataFormatError(f"{h5_path} ({pair}): {err.args[0]}") from None
    if task not in list_tasks():
        raise DataFormatError(
            f"{h5_path} ({pair}): unknown task {task!r}; known tasks: {', '.join(list_tasks())}"
        )
    instruction = instruction or load_pair_spec(robot, task).instruction

    modes = {
        str(ep.get("control_mode")) for ep in meta["episodes"] if ep.get("control_mode") is not None
    }
    env_mode = (meta.get("env_info") or {}).get("env_kwargs", {}).get("control_mode")
    motif_mode = (meta.get("motif") or {}).get("control_mode")
    modes |= {str(m) for m in (env_mode, motif_mode) if m is not None}
    if len(modes) > 1:
        raise DataFormatError(
            f"{json_path} ({pair}): mixed control modes {sorted(modes)}; one action space per "
            f"robot is needed ({spec.control_mode}) - convert with ManiSkill's replay_trajectory "
            f"--target-control-mode {spec.control_mode}"
        )
    mode = modes.pop() if modes else spec.control_mode
    if mode != spec.control_mode:
        raise DataFormatError(
            f"{json_path} ({pair}): control mode {mode!r}, but {robot}'s action space is "
            f"{spec.control_mode!r} - convert with ManiSkill's replay_trajectory "
            f"--target-control-mode {spec.control_mode}"
        )

    episodes = []
    for i, ep in enumerate(meta["episodes"]):
        seed = ep.get("episode_seed", (ep.get("reset_kwargs") or {}).get("seed", -1))
        seed = int(seed[0] if isinstance(seed, list) else (-1 if seed is None else seed))
        episodes.append(
            EpisodeInfo(
                index_in_file=i,
                episode_id=int(ep["episode_id"]),
                seed=seed,
                num_steps=int(ep.get("elapsed_steps") or -1),
            )
        )
    cams: tuple[str, ...] = ()
    if check_h5:
        if not h5_path.exists():
            raise DataFormatError(
                f"{h5_path} ({pair}): missing, but {json_path.name} lists {len(episodes)} episodes"
            )
        verify_seal(meta, h5_path, pair)
        try:
            with h5py.File(h5_path, "r") as f:
                listed = {ep.group for ep in episodes}
                unlisted = sorted(k for k in f if k.startswith("traj_") and k not in listed)
                if unlisted:
                    raise DataFormatError(
                        f"{h5_path} ({pair}): the h5 holds {len(listed) + len(unlisted)} "
                        f"trajectories but {json_path.name} lists {len(episodes)} (unlisted: "
                        f"{', '.join(unlisted[:5])}{', ...' if len(unlisted) > 5 else ''}); the "
                        "two files are out of step - regenerate the pair, or list every episode "
                        "in the json"
                    )
                for k, ep in enumerate(episodes):
                    if ep.group not in f:
                        raise DataFormatError(
                            f"{h5_path} ({pair}): {json_path.name} lists episode {ep.episode_id} "
                            f"but the h5 has no group {ep.group} (truncated file?)"
                        )
                    if "actions" not in f[ep.group]:
                        raise DataFormatError(
                            f"{h5_path} ({pair}): {ep.group} has no 'actions' dataset"
                        )
                    episodes[k] = EpisodeInfo(
                        index_in_file=ep.index_in_file,
                        episode_id=ep.episode_id,
                        seed=ep.seed,
                        num_steps=int(f[ep.group]["actions"].shape[0]),
                    )
                if episodes:
                    cams = tuple(
                        c for c in CAMERAS if f"obs/sensor_data/{c}/rgb" in f[episodes[0].group]
                    )
        except OSError as err:
            raise DataFormatError(
                f"{h5_path} ({pair}): cannot read the HDF5 file ({err}); it is corrupt or "
                "truncated - regenerate or re-download it"
            ) from None
    return PairFile(
        robot=robot,
        task=task,
        instruction=instruction,
        control_mode=mode,
        h5_path=h5_path,
        json_path=json_path,
        episodes=tuple(episodes),
        cameras=cams,
    )


def _dataset(f: h5py.File, path: str, where: str, hint: str = "") -> np.ndarray:
    if path not in f:
        raise DataFormatError(f"{where}: missing dataset '{path}'{hint}")
    return np.asarray(f[path][()])


def read_episode_arrays(
    f: h5py.File, pair: PairFile, episode: EpisodeInfo, *, cameras: tuple[str, ...] = ()
) -> dict[str, np.ndarray]:
    """Arrays of one episode, checked for shapes and finiteness.

    Returns ``actions`` (T, A), ``qpos``/``qvel`` (T+1, J), ``tcp_pose`` (T+1, 7),
    ``task_state`` (T+1, E, 7), ``progress`` (T+1,), ``terminated``/``truncated``/
    ``success`` (T,) and ``rgb/<cam>`` (T+1, H, W, 3) for each requested camera.
    """
    from motif_rl.embodiment import get_embodiment

    spec = get_embodiment(pair.robot)
    g = episode.group
    where = f"{pair.h5_path} ({pair.pair}, {g})"
    tcp_hint = (
        " (missing TCP poses: record with a motif-rl variant env, which adds "
        "obs/extra/motif_tcp_pose, or replay the file through one)"
    )
    try:
        out = {
            "actions": _dataset(f, f"{g}/actions", where),
            "qpos": _dataset(f, f"{g}/obs/agent/qpos", where),
            "qvel": _dataset(f, f"{g}/obs/agent/qvel", where),
            "tcp_pose": _dataset(f, f"{g}/obs/extra/motif_tcp_pose", where, tcp_hint),
            "task_state": _dataset(
                f, f"{g}/obs/extra/motif_task_state", where, " (record with a motif-rl variant env)"
            ),
        }
        T = out["actions"].shape[0]
        for flag in ("terminated", "truncated", "success"):
            out[flag] = (
                np.asarray(f[f"{g}/{flag}"][()], dtype=bool)
                if f"{g}/{flag}" in f
                else np.zeros(T, dtype=bool)
            )
        out["progress"] = (
            np.asarray(f[f"{g}/progress"][()], dtype=np.float32)
            if f"{g}/progress" in f
            else np.arange(T + 1, dtype=np.float32) / max(T, 1)
        )
        for cam in cameras:
            out[f"rgb/{cam}"] = _dataset(
                f,
                f"{g}/obs/sensor_data/{cam}/rgb",
                where,
                " (other episodes of this dataset have RGB)",
            )
    except OSError as err:
        raise DataFormatError(
            f"{where}: cannot read ({err}); the file is corrupt or truncated"
        ) from None

    T = out["actions"].shape[0]
    if T < 1:
        raise DataFormatError(f"{where}: episode has no actions")
    expect = {
        "actions": (T, spec.action_dim),
        "qpos": (T + 1, spec.num_joints),
        "qvel": (T + 1, spec.num_joints),
        "tcp_pose": (T + 1, 7),
        "progress": (T + 1,),
        "terminated": (T,),
        "truncated": (T,),
        "success": (T,),
    }
    for name, shape in expect.items():
        if tuple(out[name].shape) != shape:
            raise DataFormatError(
                f"{where}: '{name}' has shape {tuple(out[name].shape)}, expected {shape} "
                f"({pair.robot}: A={spec.action_dim}, J={spec.num_joints}, T={T})"
            )
    ts = out["task_state"]
    if ts.ndim != 3 or ts.shape[0] != T + 1 or ts.shape[2] != 7:
        raise DataFormatError(
            f"{where}: 'motif_task_state' has shape {tuple(ts.shape)}, expected ({T + 1}, E, 7)"
        )
    for name in ("actions", "qpos", "qvel", "tcp_pose", "task_state", "progress"):
        arr = out[name]
        bad = ~np.isfinite(arr)
        if bad.any():
            step = int(np.argwhere(bad)[0][0])
            raise DataFormatError(
                f"{where}: '{name}' holds NaN/inf (first at step {step}); drop or regenerate this "
                "episode"
            )
    q = np.linalg.norm(out["tcp_pose"][:, 3:], axis=-1)
    if not np.allclose(q, 1.0, atol=1e-2):
        raise DataFormatError(
            f"{where}: TCP quaternions are not unit length (|q| in [{q.min():.3f}, "
            f"{q.max():.3f}]); expected [x,y,z,qw,qx,qy,qz]"
        )
    check_values(out, spec, where)
    return out


def _first_outside(arr: np.ndarray, low, high) -> tuple[int, float] | None:
    bad = (arr < low) | (arr > high)
    if not bad.any():
        return None
    idx = tuple(np.argwhere(bad)[0])
    return int(idx[0]), float(arr[idx])


def check_values(arrays: dict[str, np.ndarray], spec, where: str) -> None:
    """DataFormatError naming the array, step and value when one is physically impossible:
    joint positions / targets beyond :data:`JOINT_LIMIT`, joint speeds beyond
    :data:`JOINT_SPEED_LIMIT`, TCP or object positions outside the robot's workspace box grown by
    :data:`TCP_MARGIN_M` / :data:`OBJECT_MARGIN_M`."""
    low, high = np.asarray(spec.workspace_low), np.asarray(spec.workspace_high)
    checks = (
        ("actions", arrays["actions"], -JOINT_LIMIT, JOINT_LIMIT, f"|a| <= {JOINT_LIMIT:.2f}"),
        ("qpos", arrays["qpos"], -JOINT_LIMIT, JOINT_LIMIT, f"|q| <= {JOINT_LIMIT:.2f} rad"),
        ("qvel", arrays["qvel"], -JOINT_SPEED_LIMIT, JOINT_SPEED_LIMIT, "|dq| <= 200 rad/s"),
        (
            "tcp_pose",
            arrays["tcp_pose"][..., :3],
            low - TCP_MARGIN_M,
            high + TCP_MARGIN_M,
            f"workspace box {tuple(spec.workspace_low)}..{tuple(spec.workspace_high)} m "
            f"+- {TCP_MARGIN_M} m",
        ),
        (
            "task_state",
            arrays["task_state"][..., :3],
            low - OBJECT_MARGIN_M,
            high + OBJECT_MARGIN_M,
            f"workspace box +- {OBJECT_MARGIN_M} m",
        ),
    )
    for name, arr, lo, hi, unit in checks:
        found = _first_outside(np.asarray(arr), lo, hi)
        if found is not None:
            step, value = found
            raise DataFormatError(
                f"{where}: '{name}' holds {value:.4g} at step {step}, outside what {spec.name} "
                f"can do ({unit}); the episode is corrupt - drop or regenerate it"
            )
