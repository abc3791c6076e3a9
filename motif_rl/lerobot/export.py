"""``motif-rl data export-lerobot DIR --out OUT``: a motif-rl trajectory dataset -> LeRobot v3.0,
one LeRobot dataset per robot (``OUT/<robot>/``), the key mapping of :mod:`.schema`.

Each episode of T actions becomes T + 1 frames (one per observation); the last frame's action
repeats a_{T-1}, so import (which drops the last frame's action) gives the arrays back exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from motif_rl.lerobot import schema
from motif_rl.lerobot.parquet import column, write_table, write_tasks
from motif_rl.lerobot.schema import LeRobotFormatError

FPS = 20  # ManiSkill's control frequency: one frame per control step
STAT_SAMPLE_FRAMES = 200  # camera frames per camera the image statistics are computed from


@dataclass
class ExportSummary:
    """What one robot's export wrote."""

    robot: str
    root: Path
    episodes: int
    frames: int
    tasks: list[str] = field(default_factory=list)
    cameras: list[str] = field(default_factory=list)


def _frames_of(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The (T+1, ...) per-frame columns of one episode."""
    a = arrays["actions"]
    n = a.shape[0] + 1
    last = np.ones(1, dtype=bool)
    return {
        schema.STATE: np.concatenate((arrays["qpos"], arrays["qvel"]), -1).astype(np.float32),
        schema.ACTION: np.concatenate((a, a[-1:]), 0).astype(np.float32),
        schema.TCP_POSE: arrays["tcp_pose"].astype(np.float32),
        schema.ENV_STATE: arrays["task_state"].reshape(n, -1).astype(np.float32),
        schema.PROGRESS: arrays["progress"].astype(np.float32),
        schema.SUCCESS: np.concatenate((arrays["success"], arrays["success"][-1:])),
        schema.DONE: np.concatenate((arrays["terminated"], last)),
    }


def _features(spec, env_dim: int, cams: dict[str, tuple[int, int]], fps: int) -> dict:
    J = spec.num_joints
    feats = {
        schema.STATE: schema.vector_feature(
            2 * J, [f"qpos_{i}" for i in range(J)] + [f"qvel_{i}" for i in range(J)]
        ),
        schema.ACTION: schema.vector_feature(
            spec.action_dim, [f"joint_{i}" for i in range(spec.num_arm_joints)] + ["gripper"]
        ),
        schema.TCP_POSE: schema.vector_feature(7, schema.TCP_NAMES),
        schema.ENV_STATE: schema.vector_feature(env_dim),
        schema.PROGRESS: schema.vector_feature(1),
        schema.SUCCESS: schema.vector_feature(1, dtype="bool"),
        schema.DONE: schema.vector_feature(1, dtype="bool"),
    }
    for cam, (h, w) in cams.items():
        feats[schema.IMAGE_PREFIX + cam] = schema.video_feature(h, w, fps)
    return feats


def export_robot(pair_files: list, root: Path, fps: int = FPS) -> ExportSummary:
    """Write the pairs of one robot as a LeRobot dataset at ``root`` (replaced atomically)."""
    import h5py

    from motif_rl import __version__
    from motif_rl.data.trajectory_file import read_episode_arrays
    from motif_rl.embodiment import get_embodiment
    from motif_rl.io import atomic_directory
    from motif_rl.lerobot.video import Mp4Writer

    robot = pair_files[0].robot
    spec = get_embodiment(robot)
    cams = [c for c in pair_files[0].cameras if all(c in pf.cameras for pf in pair_files)]
    tasks = list(dict.fromkeys(pf.instruction for pf in pair_files))
    columns: dict[str, list] = {}
    episodes: list[dict] = []
    motif_eps: list[dict] = []
    samples: dict[str, list[np.ndarray]] = {c: [] for c in cams}
    sizes: dict[str, tuple[int, int]] = {}
    env_dim = None
    index = 0
    with atomic_directory(root) as tmp:
        writers = {c: Mp4Writer(tmp / _video_path(schema.IMAGE_PREFIX + c), fps) for c in cams}
        ok = False
        try:
            for pf in pair_files:
                with h5py.File(pf.h5_path, "r") as f:
                    for ep in pf.episodes:
                        arrays = read_episode_arrays(f, pf, ep, cameras=tuple(cams))
                        frames = _frames_of(arrays)
                        n = frames[schema.STATE].shape[0]
                        dim = frames[schema.ENV_STATE].shape[1]
                        if env_dim not in (None, dim):
                            raise LeRobotFormatError(
                                f"{pf.h5_path} ({pf.pair}): task state has {dim // 7} entities, "
                                f"other pairs of {robot} have {env_dim // 7}; one LeRobot "
                                "dataset needs one feature shape (export the pairs separately)"
                            )
                        env_dim = dim
                        e = len(episodes)
                        row = {
                            "episode_index": e,
                            "tasks": [pf.instruction],
                            "length": n,
                            "data/chunk_index": 0,
                            "data/file_index": 0,
                            "dataset_from_index": index,
                            "dataset_to_index": index + n,
                        }
                        for cam in cams:
                            rgb = arrays[f"rgb/{cam}"]
                            if sizes.setdefault(cam, rgb.shape[1:3]) != rgb.shape[1:3]:
                                raise LeRobotFormatError(
                                    f"{pf.h5_path} ({pf.pair}): {cam} images are "
                                    f"{rgb.shape[1:3]}, earlier episodes {sizes[cam]}; one "
                                    "video feature needs one image size"
                                )
                            key = schema.IMAGE_PREFIX + cam
                            start = writers[cam].frames
                            for frame in rgb:
                                writers[cam].append(frame)
                            row[f"videos/{key}/chunk_index"] = 0
                            row[f"videos/{key}/file_index"] = 0
                            row[f"videos/{key}/from_timestamp"] = start / fps
                            row[f"videos/{key}/to_timestamp"] = (start + n) / fps
                            step = max(1, n * len(pf.episodes) // STAT_SAMPLE_FRAMES)
                            samples[cam].append(rgb[::step])
                        row["meta/episodes/chunk_index"] = 0
                        row["meta/episodes/file_index"] = 0
                        episodes.append(row)
                        frames["timestamp"] = np.arange(n, dtype=np.float32) / fps
                        frames["frame_index"] = np.arange(n, dtype=np.int64)
                        frames["episode_index"] = np.full(n, e, dtype=np.int64)
                        frames["index"] = np.arange(index, index + n, dtype=np.int64)
                        frames["task_index"] = np.full(
                            n, tasks.index(pf.instruction), dtype=np.int64
                        )
                        for k, v in frames.items():
                            columns.setdefault(k, []).append(v)
                        motif_eps.append(
                            {
                                "episode_index": e,
                                "task": pf.task,
                                "seed": ep.seed,
                                "source_episode_id": ep.episode_id,
                            }
                        )
                        index += n
            ok = True
        finally:
            for w in writers.values():
                w.close(ok)
        if not episodes:
            raise LeRobotFormatError(f"robot {robot}: its pairs hold no episodes to export")
        data = {k: np.concatenate(v) for k, v in columns.items()}
        features = _features(spec, env_dim, sizes, fps)
        dtypes = {**{k: f["dtype"] for k, f in features.items()}}
        dtypes.update({k: f["dtype"] for k, f in schema.DEFAULT_FEATURES.items()})
        write_table(
            tmp / schema.DATA_PATH.format(chunk_index=0, file_index=0),
            {k: column(v, dtypes[k]) for k, v in data.items()},
        )
        ep_cols: dict[str, pa.Array] = {}
        for key in episodes[0]:
            values = [r[key] for r in episodes]
            if key == "tasks":
                ep_cols[key] = pa.array(values, type=pa.list_(pa.string()))
            elif key.endswith("timestamp"):
                ep_cols[key] = pa.array(values, type=pa.float64())
            else:
                ep_cols[key] = pa.array(values, type=pa.int64())
        write_table(tmp / schema.EPISODES_PATH.format(chunk_index=0, file_index=0), ep_cols)
        write_tasks(tmp / schema.TASKS_PATH, tasks)
        stats = {
            k: schema.numeric_stats(v)
            for k, v in data.items()
            if dtypes[k] != "bool" and k != "episode_index"
        }
        stats.update({schema.IMAGE_PREFIX + c: schema.image_stats(
            np.concatenate(samples[c])) for c in cams})  # fmt: skip
        info = schema.empty_info(fps, features, robot, use_videos=bool(cams))
        info.update(
            total_episodes=len(episodes),
            total_frames=index,
            total_tasks=len(tasks),
            splits={"train": f"0:{len(episodes)}"},
        )
        _write_json(tmp / schema.INFO_PATH, info)
        _write_json(tmp / schema.STATS_PATH, stats)
        _write_json(
            tmp / schema.MOTIF_PATH,
            {
                "format": "motif-rl",
                "version": 1,
                "motif_rl_version": __version__,
                "robot": robot,
                "tasks": {pf.instruction: pf.task for pf in pair_files},
                "cameras": {schema.IMAGE_PREFIX + c: c for c in cams},
                "episodes": motif_eps,
            },
        )
    return ExportSummary(robot, root, len(episodes), index, [pf.task for pf in pair_files], cams)


def _video_path(video_key: str) -> str:
    return schema.VIDEO_PATH.format(video_key=video_key, chunk_index=0, file_index=0)


def _write_json(path: Path, data: dict) -> None:
    from motif_rl.io import atomic_write_json

    atomic_write_json(path, data, indent=4)


def export_lerobot(
    dataset_dir: str | Path, out: str | Path, robots: list[str] | None = None, fps: int = FPS
) -> list[ExportSummary]:
    """Export every robot of a motif-rl dataset (or ``robots``) to ``out/<robot>/``."""
    from motif_rl.data.trajectory_file import find_pair_files, read_pair_file

    pairs = [read_pair_file(p) for p in find_pair_files(dataset_dir)]
    by_robot: dict[str, list] = {}
    for pf in pairs:
        by_robot.setdefault(pf.robot, []).append(pf)
    if robots:
        missing = [r for r in robots if r not in by_robot]
        if missing:
            raise LeRobotFormatError(
                f"{dataset_dir} has no pairs of {', '.join(missing)}; it holds "
                f"{', '.join(by_robot)}"
            )
        by_robot = {r: by_robot[r] for r in robots}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return [export_robot(pfs, out / robot, fps) for robot, pfs in by_robot.items()]
