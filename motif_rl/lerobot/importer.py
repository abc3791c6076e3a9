"""``motif-rl data import-lerobot SRC --robot NAME --out DIR``: a local LeRobot v3.0 dataset ->
motif-rl's trajectory format (``DIR/<robot>/<Task>.h5`` + ``.json``, ``DIR/manifest.json``), so
that Stages I-III train on it (``data.source=demos data.dataset_dir=DIR``).

An episode of N frames becomes N observations and N - 1 actions (the last frame's action has
no next observation). A robot that is not registered becomes a **data-only embodiment**
(``DIR/embodiments/<robot>.json``, its env specs under ``DIR/envs/``; load it with
``motif-rl --plugin DIR/embodiments/<robot>.json``). Its TCP pose comes from a dataset column
(``--tcp-key``) or from forward kinematics (``--urdf FILE --tcp-link LINK``).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from motif_rl.lerobot import schema
from motif_rl.lerobot.parquet import as_array, read_tables, read_tasks
from motif_rl.lerobot.schema import LeRobotFormatError

NONE = "none"
WORKSPACE_MARGIN_M = 0.05  # a new robot's workspace box: its TCP positions' box grown by this


@dataclass
class ImportOptions:
    """Which LeRobot features hold what (defaults: the names ``export-lerobot`` writes)."""

    # joint positions [+ velocities]: (J,) or (2J,) per frame
    state_key: str = schema.STATE
    # joint-position targets + gripper command, (A,) per frame
    action_key: str = schema.ACTION
    # TCP pose [x, y, z, qw, qx, qy, qz] in the base frame (used when no --urdf is given)
    tcp_key: str = schema.TCP_POSE
    # object poses (E*7,) per frame, or "none" (task state of zeros)
    env_state_key: str = schema.ENV_STATE
    # URDF for forward kinematics of the TCP pose (instead of tcp_key)
    urdf: str | None = None
    # the TCP link in ``urdf``
    tcp_link: str | None = None
    # motif-rl task name of every episode (default: meta/motif.json, else from the LeRobot task)
    task: str | None = None
    # joints in qpos for a new robot (default: state dim, or half of it for [qpos, qvel] names)
    joints: int | None = None
    # video key -> motif-rl camera uid (base_camera / wrist_camera); names ending in one map
    cameras: dict[str, str] = field(default_factory=dict)


@dataclass
class ImportSummary:
    robot: str
    out: Path
    pairs: dict[str, int]
    data_only: bool
    robot_file: Path | None
    notes: list[str] = field(default_factory=list)


def task_name(text: str) -> str:
    """A motif-rl task name (CamelCase, alphanumeric) made from a LeRobot task string."""
    words = re.findall(r"[A-Za-z0-9]+", text)
    name = "".join(w[:1].upper() + w[1:] for w in words)[:60]
    if not name:
        raise LeRobotFormatError(f"cannot make a task name from {text!r}; pass --task NAME")
    return name if name[0].isalpha() else f"Task{name}"


def _read_motif(src: Path) -> dict:
    path = src / schema.MOTIF_PATH
    return json.loads(path.read_text()) if path.exists() else {}


def _camera_map(info: dict, opts: ImportOptions, motif: dict) -> dict[str, str]:
    from motif_rl.data.trajectory_file import CAMERAS

    out = {}
    for key, ft in info["features"].items():
        if ft["dtype"] != "video":
            continue
        cam = opts.cameras.get(key) or (motif.get("cameras") or {}).get(key)
        cam = cam or next((c for c in CAMERAS if key.endswith(c)), None)
        if cam is not None:
            if cam not in CAMERAS:
                raise LeRobotFormatError(
                    f"--camera {key}={cam}: motif-rl's cameras are {', '.join(CAMERAS)}"
                )
            out[key] = cam
    return out


class _VideoCache:
    """Decoded frames of the video file last asked for (episodes are read in file order)."""

    def __init__(self, src: Path, info: dict):
        self.src, self.pattern, self.key, self.frames = src, info.get("video_path"), None, None

    def episode(self, video_key: str, row: dict, n: int, fps: int) -> np.ndarray:
        from motif_rl.lerobot.video import read_video

        c = row[f"videos/{video_key}/chunk_index"]
        f = row[f"videos/{video_key}/file_index"]
        path = self.src / (self.pattern or schema.VIDEO_PATH).format(
            video_key=video_key, chunk_index=c, file_index=f
        )
        if self.key != path:
            self.key, self.frames = path, read_video(path)
        start = int(round(row[f"videos/{video_key}/from_timestamp"] * fps))
        clip = self.frames[start : start + n]
        if len(clip) != n:
            raise LeRobotFormatError(
                f"{path}: episode {row['episode_index']} needs frames {start}..{start + n - 1}, "
                f"the video has {len(self.frames)}"
            )
        return clip


def _episode_arrays(
    rows, ep_row: dict, info: dict, opts: ImportOptions, J: int, fk, cams, videos, where: str
) -> dict[str, np.ndarray]:
    """The trajectory-format arrays of one episode from its frame rows."""
    fps = int(info["fps"])
    feats = info["features"]
    state = as_array(rows, opts.state_key).astype(np.float32)
    act = as_array(rows, opts.action_key).astype(np.float32)
    n = len(state)
    if n < 2:
        raise LeRobotFormatError(f"{where}: {n} frame(s); an episode needs at least 2")
    qpos = state[:, :J]
    if state.shape[1] == 2 * J:
        qvel = state[:, J:]
    else:  # positions only: velocities by finite differences at the dataset's fps
        qvel = np.gradient(qpos, 1.0 / fps, axis=0).astype(np.float32)
    if fk is not None:
        names = (feats[opts.state_key].get("names") or None) if opts.state_key in feats else None
        tcp = fk.tcp_pose(qpos, names if isinstance(names, list) else None)
    else:
        tcp = as_array(rows, opts.tcp_key).astype(np.float32)
    if opts.env_state_key != NONE and opts.env_state_key in feats:
        env = as_array(rows, opts.env_state_key).astype(np.float32)
        task_state = env.reshape(n, -1, 7)
    else:
        task_state = np.zeros((n, 1, 7), dtype=np.float32)
        task_state[..., 3] = 1.0
    T = n - 1
    success = (
        as_array(rows, schema.SUCCESS).astype(bool).reshape(n)[:T]
        if schema.SUCCESS in feats
        else np.arange(T) == T - 1  # a demonstration ends in success
    )
    done = (
        as_array(rows, schema.DONE).astype(bool).reshape(n)[:T]
        if schema.DONE in feats
        else success.copy()
    )
    progress = (
        as_array(rows, schema.PROGRESS).astype(np.float32).reshape(n)
        if schema.PROGRESS in feats
        else (np.arange(n, dtype=np.float64) / T).astype(np.float32)
    )
    out = {
        "actions": act[:T],
        "qpos": qpos,
        "qvel": qvel,
        "tcp_pose": tcp,
        "task_state": task_state,
        "progress": progress,
        "success": success,
        "terminated": done,
        "truncated": np.zeros(T, dtype=bool),
    }
    for key, cam in cams.items():
        out[f"rgb/{cam}"] = videos.episode(key, ep_row, n, fps)
    return out


def _check_shapes(info: dict, opts: ImportOptions, where: str, fk) -> tuple[int, int]:
    """(state dim, action dim), checking the TCP and environment-state features."""
    state_dim = schema.feature_dim(info, opts.state_key, where)
    action_dim = schema.feature_dim(info, opts.action_key, where)
    if fk is None:
        if opts.tcp_key not in info["features"]:
            raise LeRobotFormatError(
                f"{where}: no TCP pose feature {opts.tcp_key!r}; Stage I needs the end-effector "
                "pose: name its column with --tcp-key KEY, or give --urdf FILE --tcp-link LINK "
                "to compute it from the joint positions"
            )
        dim = schema.feature_dim(info, opts.tcp_key, where)
        if dim != 7:
            raise LeRobotFormatError(
                f"{where}: feature {opts.tcp_key!r} has shape ({dim},), expected (7,) = "
                "[x, y, z, qw, qx, qy, qz] in the robot base frame (convert it, or use --urdf)"
            )
    if opts.env_state_key != NONE and opts.env_state_key in info["features"]:
        dim = schema.feature_dim(info, opts.env_state_key, where)
        if dim % 7:
            raise LeRobotFormatError(
                f"{where}: feature {opts.env_state_key!r} has shape ({dim},), expected E*7 "
                "(one [x, y, z, qw, qx, qy, qz] pose per object); pass --env-state-key none to "
                "import without object poses"
            )
    return state_dim, action_dim


def _robot_dims(robot: str, state_dim: int, action_dim: int, info: dict, opts, where: str):
    """(registered spec or None, J): the robot's joints, checked against the features."""
    from motif_rl.embodiment import get_embodiment

    try:
        spec = get_embodiment(robot)
    except KeyError:
        spec = None
    if spec is not None:
        J = spec.num_joints
        if state_dim not in (J, 2 * J):
            raise LeRobotFormatError(
                f"{where}: {opts.state_key!r} has shape ({state_dim},), but robot {robot!r} has "
                f"{J} joints (expected ({J},) positions or ({2 * J},) positions + velocities); "
                "import under a new --robot name (a data-only robot) or pick the right dataset"
            )
        if action_dim != spec.action_dim:
            raise LeRobotFormatError(
                f"{where}: {opts.action_key!r} has shape ({action_dim},), but robot {robot!r} "
                f"acts with {spec.action_dim} values ({spec.num_arm_joints} arm joints + "
                "gripper); import under a new --robot name or pick the right dataset"
            )
        return spec, J
    names = info["features"][opts.state_key].get("names") or []
    velocities = isinstance(names, list) and any(str(n).startswith("qvel") for n in names)
    J = opts.joints or (state_dim // 2 if velocities else state_dim)
    if state_dim not in (J, 2 * J):
        raise LeRobotFormatError(
            f"{where}: {opts.state_key!r} has shape ({state_dim},), which is neither --joints "
            f"{J} positions nor {J} positions + velocities"
        )
    if action_dim < 2:
        raise LeRobotFormatError(
            f"{where}: {opts.action_key!r} has shape ({action_dim},); motif-rl's action is arm "
            "joint targets + one gripper command (at least 2 values)"
        )
    return None, J


def _new_spec(robot: str, J: int, action_dim: int, episodes: list[dict], tcp: dict):
    from motif_rl.embodiment.data_only import data_only_embodiment

    pos = np.concatenate([e["tcp_pose"][:, :3] for e in episodes])
    grip = np.concatenate([e["actions"][:, -1] for e in episodes])
    g_open, g_closed = float(grip.max()), float(grip.min())
    if g_open == g_closed:
        g_open = g_closed + 1.0
    return data_only_embodiment(
        robot,
        action_dim=action_dim,
        num_joints=J,
        workspace_low=tuple(pos.min(0) - WORKSPACE_MARGIN_M),
        workspace_high=tuple(pos.max(0) + WORKSPACE_MARGIN_M),
        gripper_open=g_open,
        gripper_closed=g_closed,
        tcp_link=tcp.get("link", ""),
        env_dir="../envs",
    )


def _write_pair(out: Path, spec, task: str, instruction: str, episodes: list[dict]) -> None:
    """``out/<robot>/<task>.h5`` + ``.json`` in the trajectory format (checksummed, sealed)."""
    import h5py

    from motif_rl.data.trajectory_file import (
        FORMAT_VERSION,
        pair_paths,
        seal,
        write_json,
    )
    from motif_rl.io import atomic_output

    h5_path, json_path = pair_paths(out, spec.name, task)
    meta_eps = []
    with atomic_output(h5_path) as tmp:
        with h5py.File(tmp, "w") as f:
            for k, ep in enumerate(episodes):
                g = f.create_group(f"traj_{k}")

                def put(name, data, g=g):
                    g.create_dataset(name, data=data, fletcher32=data.size > 0)

                put("actions", ep["actions"])
                for flag in ("terminated", "truncated", "success"):
                    put(flag, ep[flag])
                put("progress", ep["progress"])
                put("obs/agent/qpos", ep["qpos"])
                put("obs/agent/qvel", ep["qvel"])
                put("obs/extra/motif_tcp_pose", ep["tcp_pose"])
                put("obs/extra/motif_task_state", ep["task_state"])
                for key, v in ep.items():
                    if key.startswith("rgb/"):
                        put(f"obs/sensor_data/{key[4:]}/rgb", v)
                T = ep["actions"].shape[0]
                meta_eps.append(
                    {
                        "episode_id": k,
                        "episode_seed": ep["seed"],
                        "reset_kwargs": {"seed": ep["seed"]},
                        "control_mode": spec.control_mode,
                        "elapsed_steps": T,
                        "success": bool(ep["success"][-1]),
                        "lerobot_episode_index": ep["lerobot_episode_index"],
                    }
                )
        sealed = seal({"motif": {}}, tmp)["motif"]
    meta = {
        "env_info": {
            "env_id": f"Motif-{task}-{spec.name}-v1",
            "env_kwargs": {"obs_mode": "state_dict", "control_mode": spec.control_mode},
            "max_episode_steps": max(e["actions"].shape[0] for e in episodes),
        },
        "episodes": meta_eps,
        "motif": {
            "format_version": FORMAT_VERSION,
            "robot": spec.name,
            "task": task,
            "instruction": instruction,
            "control_mode": spec.control_mode,
            "obs": "rgb" if any(k.startswith("rgb/") for k in episodes[0]) else "state",
            "source": "lerobot",
            **sealed,
        },
    }
    write_json(json_path, meta)


def _task_yaml(task: str, instruction: str, steps: int, entities: int) -> str:
    import yaml

    body = {
        "task": task,
        # No ManiSkill env: a task known only from a dataset (data-only).
        "env_id": "none",
        "instruction": instruction,
        "max_episode_steps": int(steps),
        "entities": [f"object_{i}" for i in range(min(max(entities, 1), 3))],
    }
    return "# Written by `motif-rl data import-lerobot`: a task known only from a dataset.\n" + (
        yaml.safe_dump(body, sort_keys=False)
    )


def import_lerobot(
    src: str | Path, robot: str, out: str | Path, opts: ImportOptions | None = None
) -> ImportSummary:
    """Import the LeRobot dataset at ``src`` as robot ``robot`` into ``out`` (replaced
    atomically); checks every episode with the trajectory reader afterwards."""
    from motif_rl.data.trajectory_file import MANIFEST, check_values
    from motif_rl.embodiment.data_only import register_data_only_file, spec_to_file_dict
    from motif_rl.envs.spec import MAX_TASK_ENTITIES, list_tasks
    from motif_rl.io import atomic_directory, atomic_write_json, atomic_write_text

    opts = opts or ImportOptions()
    src, out = Path(src), Path(out)
    info = schema.read_info(src)
    where = str(src)
    if (opts.urdf is None) != (opts.tcp_link is None):
        raise LeRobotFormatError("--urdf and --tcp-link go together (the URDF and its TCP link)")
    fk = None
    if opts.urdf:
        from motif_rl.lerobot.kinematics import UrdfChain

        fk = UrdfChain(opts.urdf, opts.tcp_link)
    state_dim, action_dim = _check_shapes(info, opts, where, fk)
    spec, J = _robot_dims(robot, state_dim, action_dim, info, opts, where)
    motif = _read_motif(src)
    cams = _camera_map(info, opts, motif)
    tasks = read_tasks(src)
    data = read_tables(src, "data")
    ep_table = read_tables(src, "meta/episodes")
    for col in ("episode_index", "task_index", "frame_index", opts.state_key, opts.action_key):
        if col not in data.column_names:
            raise LeRobotFormatError(
                f"{src / 'data'}: the parquet files have no column {col!r} (columns: "
                f"{', '.join(data.column_names)})"
            )
    ep_index = as_array(data, "episode_index")
    order = np.lexsort((as_array(data, "frame_index"), ep_index))
    data, ep_index = data.take(order), ep_index[order]
    task_index = as_array(data, "task_index")
    bounds = np.flatnonzero(np.diff(ep_index)) + 1
    starts = np.concatenate(([0], bounds))
    ends = np.concatenate((bounds, [len(ep_index)]))
    rows_of = {int(ep_index[s]): (int(s), int(e)) for s, e in zip(starts, ends)}
    seeds = {e["episode_index"]: e.get("seed", -1) for e in motif.get("episodes", [])}
    motif_tasks = motif.get("tasks") or {}
    videos = _VideoCache(src, info)

    pairs: dict[str, dict] = {}  # motif task -> {"instruction", "episodes"}
    for ep_row in ep_table.to_pylist():
        e = int(ep_row["episode_index"])
        if e not in rows_of:
            raise LeRobotFormatError(
                f"{src}: meta/episodes lists episode {e} but data/ has no frames of it"
            )
        s, t = rows_of[e]
        text = tasks.get(int(task_index[s]))
        if text is None:
            raise LeRobotFormatError(
                f"{src}: episode {e} has task_index {int(task_index[s])}, which "
                "meta/tasks.parquet does not list"
            )
        name = opts.task or motif_tasks.get(text) or task_name(text)
        arrays = _episode_arrays(
            data.slice(s, t - s), ep_row, info, opts, J, fk, cams, videos, f"{src} episode {e}"
        )
        arrays["seed"] = int(seeds.get(e, -1))
        arrays["lerobot_episode_index"] = e
        pair = pairs.setdefault(name, {"instruction": text, "episodes": []})
        pair["episodes"].append(arrays)
    if not pairs:
        raise LeRobotFormatError(f"{src}: meta/episodes lists no episodes")

    all_eps = [a for p in pairs.values() for a in p["episodes"]]
    tcp_src = (
        {"source": "urdf", "urdf": str(Path(opts.urdf).resolve()), "link": opts.tcp_link}
        if fk is not None
        else {"source": "column", "key": opts.tcp_key}
    )
    data_only = spec is None
    if data_only:
        spec = _new_spec(robot, J, action_dim, all_eps, tcp_src)
    for name, pair in pairs.items():
        for arrays in pair["episodes"]:
            ew = f"{src} ({robot}/{name}, episode {arrays['lerobot_episode_index']})"
            q = np.linalg.norm(arrays["tcp_pose"][:, 3:], axis=-1)
            if not np.allclose(q, 1.0, atol=1e-2):
                raise LeRobotFormatError(
                    f"{ew}: TCP quaternions are not unit length (|q| in [{q.min():.3f}, "
                    f"{q.max():.3f}]); {opts.tcp_key!r} must be [x, y, z, qw, qx, qy, qz]"
                )
            try:
                check_values(arrays, spec, ew)
            except ValueError as err:
                raise LeRobotFormatError(str(err)) from None

    known = set(list_tasks())
    new_tasks = [n for n in pairs if n not in known]
    robot_file = out / "embodiments" / f"{robot}.json" if data_only else None
    with atomic_directory(out) as tmp:
        manifest = {"format_version": 1, "generator": "motif-rl data import-lerobot",
                    "source": str(src.resolve()), "robot": robot, "pairs": {}}  # fmt: skip
        for name, pair in pairs.items():
            _write_pair(tmp, spec, name, pair["instruction"], pair["episodes"])
            manifest["pairs"][f"{robot}/{name}"] = {
                "h5": f"{robot}/{name}.h5",
                "json": f"{robot}/{name}.json",
                "episodes": len(pair["episodes"]),
                "seeds": [a["seed"] for a in pair["episodes"]],
            }
        atomic_write_json(tmp / MANIFEST, manifest, indent=1)
        if data_only or new_tasks:
            atomic_write_text(
                tmp / "envs" / "robots" / f"{robot}.yaml",
                "# Written by `motif-rl data import-lerobot`: a data-only robot (no simulator).\n"
                "layout: {center: [0.0, 0.0], scale: 1.0}\n",
            )
        for name in new_tasks:
            pair = pairs[name]
            steps = max(a["actions"].shape[0] for a in pair["episodes"])
            ents = pair["episodes"][0]["task_state"].shape[1]
            atomic_write_text(
                tmp / "envs" / "tasks" / f"{name}.yaml",
                _task_yaml(name, pair["instruction"], steps, min(ents, MAX_TASK_ENTITIES)),
            )
        if data_only:
            atomic_write_json(
                tmp / "embodiments" / f"{robot}.json",
                spec_to_file_dict(spec, tcp_src, env_dir="../envs"),
            )
    notes = []
    if data_only:
        register_data_only_file(robot_file)
    if data_only or not new_tasks:
        _verify(out, robot, list(pairs))
    else:
        notes.append(
            f"tasks {', '.join(new_tasks)} are new: their specs are in {out / 'envs'}; set "
            f"MOTIF_ENV_SPECS={out / 'envs'} when training on them"
        )
    counts = {name: len(p["episodes"]) for name, p in pairs.items()}
    return ImportSummary(robot, out, counts, data_only, robot_file, notes)


def _verify(out: Path, robot: str, tasks: list[str]) -> None:
    """Read every written episode back through the data loader's own checks."""
    import h5py

    from motif_rl.data.trajectory_file import pair_paths, read_episode_arrays, read_pair_file

    for task in tasks:
        pf = read_pair_file(pair_paths(out, robot, task)[0])
        with h5py.File(pf.h5_path, "r") as f:
            for ep in pf.episodes:
                read_episode_arrays(f, pf, ep, cameras=pf.cameras)
