"""Metric logging to TensorBoard and a long-format CSV (``step,name,value``) side by side."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from motif_rl.io import atomic_output


class MetricsLogger:
    """``log(step, {"train/loss_recon": 0.1, ...})`` -> ``<run>/metrics.csv`` and ``<run>/tb``.

    On resume from ``start_step``, rows logged after that step by the interrupted run are
    dropped from the CSV (atomically) and TensorBoard purges them (``purge_step``).
    """

    def __init__(self, run_dir: str | Path, start_step: int = 0, tensorboard: bool = True):
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.csv_path = self.run_dir / "metrics.csv"
        if start_step > 0 and self.csv_path.exists():
            self._truncate_after(start_step)
        new = not self.csv_path.exists()
        self._fh = open(self.csv_path, "a", newline="")  # noqa: SIM115 (kept open for the run; closed in close())
        self._csv = csv.writer(self._fh)
        if new:
            self._csv.writerow(["step", "name", "value"])
        self._tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(
                str(self.run_dir / "tb"), purge_step=start_step if start_step > 0 else None
            )

    def _truncate_after(self, step: int) -> None:
        with open(self.csv_path, newline="") as fh:
            rows = list(csv.reader(fh))
        keep = rows[:1] + [r for r in rows[1:] if r and int(r[0]) <= step]
        with atomic_output(self.csv_path) as tmp, open(tmp, "w", newline="") as fh:
            csv.writer(fh).writerows(keep)

    def log(self, step: int, values: dict[str, float]) -> None:
        for name, value in values.items():
            value = float(value)
            self._csv.writerow([step, name, repr(value) if math.isfinite(value) else str(value)])
            if self._tb is not None:
                self._tb.add_scalar(name, value, step)
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()
        if self._tb is not None:
            self._tb.close()


class NullLogger:
    """What non-main ranks log metrics to: nothing (rank 0 writes metrics.csv and TensorBoard)."""

    def log(self, step: int, values: dict[str, float]) -> None:
        pass

    def close(self) -> None:
        pass


def rank_logger(is_main: bool, run_dir: str | Path, start_step: int = 0):
    """``MetricsLogger`` on rank 0, a ``NullLogger`` that drops everything on the other ranks."""
    return MetricsLogger(run_dir, start_step=start_step) if is_main else NullLogger()
