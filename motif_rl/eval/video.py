"""MP4 rollouts from the human-view camera, labelled by outcome.

Each frame gets a coloured border (green: the task was solved at some step of the
episode, red: never) and the file name says it too:
``<robot>_<Task>_seed<seed>_<success|failure>.mp4``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from motif_rl.io import atomic_output

BORDER = 8
GREEN, RED = np.array([40, 200, 60], np.uint8), np.array([220, 40, 40], np.uint8)


def label_frames(frames: list[np.ndarray], success: bool) -> np.ndarray:
    """(T, H, W, 3) uint8 frames with an outcome-coloured border."""
    video = np.stack(frames).astype(np.uint8, copy=True)
    color = GREEN if success else RED
    video[:, :BORDER], video[:, -BORDER:], video[:, :, :BORDER], video[:, :, -BORDER:] = (
        color,
        color,
        color,
        color,
    )
    return video


def write_video(
    out_dir: str | os.PathLike,
    robot: str,
    task: str,
    seed: int,
    frames: list[np.ndarray],
    success: bool,
    fps: int = 20,
) -> Path:
    """Write the labelled MP4 atomically and return its path."""
    import imageio

    path = Path(out_dir) / f"{robot}_{task}_seed{seed}_{'success' if success else 'failure'}.mp4"
    with atomic_output(path, suffix=".mp4") as tmp:
        imageio.mimwrite(tmp, label_frames(frames, success), fps=fps, macro_block_size=1)
    return path
