"""LeRobot's on-disk dataset format v3.0, and how motif-rl's trajectory keys map onto it.

Layout of one dataset root (facts from huggingface/lerobot ``src/lerobot/datasets/utils.py``:
``INFO_PATH``, ``DEFAULT_DATA_PATH``, ``DEFAULT_VIDEO_PATH``, ``DEFAULT_FEATURES``,
``create_empty_dataset_info``; and ``lerobot_dataset.py``: the episode metadata columns)::

    meta/info.json                          codebase_version "v3.0", fps, features, totals, paths
    meta/stats.json                         {feature: {min, max, mean, std, count, q01..q99}}
    meta/tasks.parquet                      pandas frame: index "task" (the string), task_index
    meta/episodes/chunk-000/file-000.parquet  one row per episode (length, tasks, index ranges,
                                            data/ and videos/<key>/ chunk + file, timestamps)
    data/chunk-000/file-000.parquet         one row per frame: features + timestamp,
                                            frame_index, episode_index, index, task_index
    videos/<key>/chunk-000/file-000.mp4     camera frames of all episodes, back to back

Key mapping (one frame per observation, see docs/datasets.md):

    motif-rl (h5, per episode)          LeRobot feature (per frame)
    [qpos, qvel]  (T+1, 2J)             observation.state            (2J,) float32
    actions       (T, A)                action                       (A,)  float32 (last frame
                                                                      repeats a_{T-1})
    motif_tcp_pose (T+1, 7)             observation.tcp_pose         (7,)  [x,y,z,qw,qx,qy,qz]
    motif_task_state (T+1, E, 7)        observation.environment_state (E*7,)
    progress (T+1,)                     progress                     (1,)
    success / terminated (T,)           next.success / next.done     (1,) bool
    sensor_data/<cam>/rgb (T+1,H,W,3)   observation.images.<cam>     video (H, W, 3)
    motif.instruction                   the episode's task (meta/tasks.parquet)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000  # files per chunk folder (LeRobot's DEFAULT_CHUNK_SIZE)
DATA_FILES_SIZE_MB = 100
VIDEO_FILES_SIZE_MB = 200
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
# motif-rl's own notes (robot, task names, seeds, cameras); LeRobot ignores the file.
MOTIF_PATH = "meta/motif.json"
CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}"
EPISODES_PATH = "meta/episodes/" + CHUNK_FILE + ".parquet"
DATA_PATH = "data/" + CHUNK_FILE + ".parquet"
VIDEO_PATH = "videos/{video_key}/" + CHUNK_FILE + ".mp4"

STATE = "observation.state"
ACTION = "action"
TCP_POSE = "observation.tcp_pose"
ENV_STATE = "observation.environment_state"
PROGRESS = "progress"
DONE = "next.done"
SUCCESS = "next.success"
IMAGE_PREFIX = "observation.images."
TCP_NAMES = ["x", "y", "z", "qw", "qx", "qy", "qz"]

# Columns every LeRobot frame has (LeRobot's DEFAULT_FEATURES).
DEFAULT_FEATURES = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
VIDEO_CODEC = "h264"  # decodable by LeRobot's torchcodec / pyav backends
VIDEO_PIX_FMT = "yuv420p"
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}


class LeRobotFormatError(ValueError):
    """A folder that is not a LeRobot v3.0 dataset, or one whose features do not fit the robot
    (the message names the file and the fix)."""


def vector_feature(dim: int, names: list[str] | None = None, dtype: str = "float32") -> dict:
    """The ``info.json`` entry of a 1-D feature."""
    return {"dtype": dtype, "shape": [int(dim)], "names": names}


def video_feature(height: int, width: int, fps: int) -> dict:
    """The ``info.json`` entry of a camera stored as mp4 video."""
    return {
        "dtype": "video",
        "shape": [int(height), int(width), 3],
        "names": ["height", "width", "channels"],
        "info": {
            "video.height": int(height),
            "video.width": int(width),
            "video.codec": VIDEO_CODEC,
            "video.pix_fmt": VIDEO_PIX_FMT,
            "video.is_depth_map": False,
            "video.fps": int(fps),
            "video.channels": 3,
            "has_audio": False,
        },
    }


def empty_info(fps: int, features: dict, robot_type: str, use_videos: bool) -> dict:
    """``meta/info.json`` before the totals are filled in (LeRobot's create_empty_dataset_info)."""
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "total_episodes": 0,
        "total_frames": 0,
        "total_tasks": 0,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILES_SIZE_MB,
        "video_files_size_in_mb": VIDEO_FILES_SIZE_MB,
        "fps": int(fps),
        "splits": {},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH if use_videos else None,
        "features": {**features, **DEFAULT_FEATURES},
    }


def read_info(root: str | Path) -> dict:
    """``meta/info.json`` of a LeRobot v3.0 dataset root, checked; LeRobotFormatError otherwise."""
    root = Path(root)
    path = root / INFO_PATH
    if not root.is_dir():
        raise LeRobotFormatError(f"{root} is not a folder; give the root of a LeRobot dataset")
    if not path.exists():
        hint = ""
        subs = sorted(p.parent.parent.name for p in root.glob(f"*/{INFO_PATH}"))
        if subs:
            hint = f" (its subfolders {', '.join(subs)} are datasets: name one of them)"
        raise LeRobotFormatError(
            f"{path} is missing: {root} is not a LeRobot dataset root{hint}; a LeRobot v3.0 "
            "dataset has meta/info.json, meta/tasks.parquet, meta/episodes/ and data/ (download "
            "it first, e.g. `huggingface-cli download --repo-type dataset REPO --local-dir DIR`)"
        )
    try:
        info = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise LeRobotFormatError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(info, dict):
        raise LeRobotFormatError(f"{path}: expected a JSON object")
    version = str(info.get("codebase_version", ""))
    if not version.startswith("v3."):
        raise LeRobotFormatError(
            f"{path}: codebase_version {version or '(none)'!r}; motif-rl reads LeRobot's v3.0 "
            "format - convert older datasets with lerobot's "
            "`python -m lerobot.datasets.v30.convert_dataset_v21_to_v30 --repo-id=...`"
        )
    for key in ("fps", "features"):
        if key not in info:
            raise LeRobotFormatError(f"{path}: missing the required key {key!r}")
    if not isinstance(info["features"], dict):
        raise LeRobotFormatError(f"{path}: 'features' must be a mapping of feature name -> spec")
    for name, ft in info["features"].items():
        if not isinstance(ft, dict) or "dtype" not in ft or "shape" not in ft:
            raise LeRobotFormatError(f"{path}: feature {name!r} needs 'dtype' and 'shape'")
    return info


def feature_dim(info: dict, key: str, where: str) -> int:
    """Length of the 1-D feature ``key``; LeRobotFormatError naming it when absent or not 1-D."""
    ft = info["features"].get(key)
    if ft is None:
        numeric = sorted(
            k for k, f in info["features"].items() if f["dtype"] not in ("video", "image", "string")
        )
        raise LeRobotFormatError(
            f"{where}: no feature {key!r}; its numeric features are {', '.join(numeric)} (name "
            "the right one with the matching --*-key option)"
        )
    shape = tuple(ft["shape"])
    if len(shape) != 1:
        raise LeRobotFormatError(f"{where}: feature {key!r} has shape {shape}, expected (n,)")
    return int(shape[0])


def numeric_stats(x: np.ndarray) -> dict[str, list]:
    """LeRobot's per-feature statistics of (N, D) values: min, max, mean, std, count, quantiles."""
    x = np.asarray(x, dtype=np.float64).reshape(len(x), -1)
    out = {
        "min": x.min(0).tolist(),
        "max": x.max(0).tolist(),
        "mean": x.mean(0).tolist(),
        "std": x.std(0).tolist(),
        "count": [int(len(x))],
    }
    for name, q in QUANTILES.items():
        out[name] = np.quantile(x, q, axis=0).tolist()
    return out


def image_stats(frames: np.ndarray) -> dict[str, list]:
    """Per-channel statistics of (N, H, W, 3) uint8 frames in [0, 1], shaped (3, 1, 1) as LeRobot
    stores them."""
    x = np.asarray(frames, dtype=np.float64).reshape(-1, 3) / 255.0

    def c(v):
        return np.asarray(v).reshape(3, 1, 1).tolist()

    out = {
        "min": c(x.min(0)),
        "max": c(x.max(0)),
        "mean": c(x.mean(0)),
        "std": c(x.std(0)),
        "count": [int(len(frames))],
    }
    for name, q in QUANTILES.items():
        out[name] = c(np.quantile(x, q, axis=0))
    return out
