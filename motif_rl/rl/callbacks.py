"""SB3 callbacks of a residual run: the learning curve and periodic checkpoints."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback

from motif_rl.io import atomic_write_text

CURVE_FIELDS = ("env_steps", "episode_return", "episode_length", "success_once", "success_at_end")


def read_curve(path: str | Path) -> list[dict]:
    """Rows of a curve.csv (numbers parsed); [] if there is none."""
    path = Path(path)
    if not path.is_file():
        return []
    with open(path) as fh:
        return [
            {
                "env_steps": int(r["env_steps"]),
                "episode_return": float(r["episode_return"]),
                "episode_length": int(r["episode_length"]),
                "success_once": int(r["success_once"]),
                "success_at_end": int(r["success_at_end"]),
            }
            for r in csv.DictReader(fh)
        ]


def write_curve(path: str | Path, rows: list[dict]) -> None:
    """Write curve.csv atomically."""
    path = Path(path)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CURVE_FIELDS)
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


class CurveCallback(BaseCallback):
    """One row per finished training episode: env steps so far, return, length, success (from
    the Monitor / VecMonitor episode info and the residual env's infos)."""

    def __init__(self, rows: list[dict] | None = None):
        super().__init__()
        self.rows: list[dict] = list(rows or [])

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done and "episode" in info:
                self.rows.append(
                    {
                        "env_steps": int(self.num_timesteps),
                        "episode_return": float(info["episode"]["r"]),
                        "episode_length": int(info["episode"]["l"]),
                        "success_once": int(bool(info.get("is_success", False))),
                        "success_at_end": int(bool(info.get("success", False))),
                    }
                )
        return True


class PeriodicCheckpoint(BaseCallback):
    """Call ``save(model)`` every ``every`` env steps (counted over all workers)."""

    def __init__(self, every: int, save):
        super().__init__()
        self.every, self.save = every, save
        self._next = None

    def _on_training_start(self) -> None:
        self._next = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self.save(self.model)
            self._next = (self.num_timesteps // self.every + 1) * self.every
        return True
