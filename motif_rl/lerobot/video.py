"""Camera frames <-> mp4 files (imageio + its bundled ffmpeg): h264, yuv420p, a keyframe every
2 frames (LeRobot seeks to single frames), constant frame rate so frame ``i`` sits at ``i / fps``.
Lossy: decoded pixels differ from the originals by a few levels."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motif_rl.io import atomic_output
from motif_rl.lerobot.schema import LeRobotFormatError


class Mp4Writer:
    """Append (H, W, 3) uint8 frames (even H and W) to an mp4 file, published atomically on
    :meth:`close`; ``frames`` counts what was written."""

    def __init__(self, path: Path, fps: int, crf: int = 18):
        import imageio.v2 as imageio

        self.path, self.frames = Path(path), 0
        self._out = atomic_output(self.path, suffix=".mp4")
        tmp = self._out.__enter__()
        self._writer = imageio.get_writer(
            tmp,
            format="FFMPEG",
            fps=fps,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=1,
            ffmpeg_log_level="error",
            output_params=["-crf", str(crf), "-g", "2"],
        )

    def append(self, frame: np.ndarray) -> None:
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"video frames must be (H, W, 3) uint8, got {frame.shape}")
        if frame.shape[0] % 2 or frame.shape[1] % 2:
            raise ValueError(
                f"h264 (yuv420p) needs even image sizes, got {frame.shape[:2]}; crop or "
                "re-render the images"
            )
        self._writer.append_data(frame)
        self.frames += 1

    def close(self, ok: bool = True) -> None:
        """Finish the file (``ok=False``: drop it)."""
        self._writer.close()
        if ok:
            self._out.__exit__(None, None, None)
        else:
            self._out.__exit__(RuntimeError, RuntimeError("video aborted"), None)  # drops tmp


def read_video(path: Path) -> np.ndarray:
    """All frames of an mp4 file, (N, H, W, 3) uint8."""
    import imageio.v2 as imageio

    if not path.exists():
        raise LeRobotFormatError(f"{path} is missing (meta/episodes names it as a video file)")
    try:
        reader = imageio.get_reader(path, format="FFMPEG")
        try:
            frames = [np.asarray(f) for f in reader]
        finally:
            reader.close()
    except (OSError, RuntimeError) as err:
        raise LeRobotFormatError(f"{path}: cannot decode the video ({err})") from None
    if not frames:
        raise LeRobotFormatError(f"{path}: the video holds no frames")
    return np.stack(frames)
