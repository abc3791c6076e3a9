"""SB3 callbacks of a residual run: the learning curve and periodic checkpoints."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback

from motif_rl.io import atomic_write_text

CURVE_FIELDS = (
    "env_steps",
    "episode_return",
    "episode_length",
    "success_once",
    "success_at_end",
    "train_seconds",
    "agent_steps",
)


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
                # curves written before the column existed have none
                "train_seconds": float(r.get("train_seconds") or "nan"),
                # SB3 steps (chunks for a noise-space run); older curves: one per env step
                "agent_steps": int(r.get("agent_steps") or r["env_steps"]),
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
    the Monitor / VecMonitor episode info and the residual env's infos), the run's training
    wall time then (``clock()``, seconds summed over resumes) and SB3's step count.

    Env steps: one per SB3 step, plus ``info["env_steps"] - 1`` where an env reports that it
    ran several (a noise-space env runs a whole chunk per step); continued across a resume
    from the last row. ``episode_length`` is Monitor's, in SB3 steps."""

    def __init__(self, rows: list[dict] | None = None, clock=None):
        super().__init__()
        self.rows: list[dict] = list(rows or [])
        self.clock = clock
        last = self.rows[-1] if self.rows else None
        self.extra_env_steps = 0 if last is None else last["env_steps"] - last["agent_steps"]

    @property
    def env_steps(self) -> int:
        """Env steps so far (all workers)."""
        return int(self.num_timesteps) + self.extra_env_steps

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        self.extra_env_steps += sum(int(info.get("env_steps", 1)) - 1 for info in infos)
        for info, done in zip(infos, self.locals["dones"]):
            if done and "episode" in info:
                self.rows.append(
                    {
                        "env_steps": self.env_steps,
                        "agent_steps": int(self.num_timesteps),
                        "episode_return": float(info["episode"]["r"]),
                        "episode_length": int(info["episode"]["l"]),
                        "success_once": int(bool(info.get("is_success", False))),
                        "success_at_end": int(bool(info.get("success", False))),
                        "train_seconds": float(self.clock()) if self.clock else float("nan"),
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


class TimeBudget(BaseCallback):
    """Stop training once ``seconds()`` (the run's training wall time, summed over resumes)
    reaches ``budget_s``; ``budget_s <= 0`` never stops."""

    def __init__(self, budget_s: float, seconds):
        super().__init__()
        self.budget_s, self.seconds = budget_s, seconds
        self.stopped = False

    def budget_spent(self) -> bool:
        return self.budget_s > 0 and self.seconds() >= self.budget_s

    def _on_step(self) -> bool:
        if self.budget_spent():
            self.stopped = True
            return False
        return True


class SuccessProgress(BaseCallback):
    """A progress bar over env steps showing the running success rate and return of the last
    ``window`` training episodes (read from ``curve``'s rows). SB3's own bar shows neither."""

    def __init__(self, total: int, curve: CurveCallback, window: int = 20):
        super().__init__()
        self.total, self.curve, self.window = total, curve, window
        self.bar = None
        self._shown = -1

    def _on_training_start(self) -> None:
        from motif_rl.progress import progress_bar

        self.bar = progress_bar(
            total=self.total, initial=int(self.num_timesteps), desc="residual", unit="step"
        )

    def _on_step(self) -> bool:
        self.bar.update(int(self.num_timesteps) - self.bar.n)
        rows = self.curve.rows
        if rows and len(rows) != self._shown:
            last = rows[-self.window :]
            self.bar.set_postfix(
                success=f"{100.0 * sum(r['success_once'] for r in last) / len(last):.0f}%",
                ret=f"{sum(r['episode_return'] for r in last) / len(last):.1f}",
                episodes=len(rows),
            )
            self._shown = len(rows)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()
