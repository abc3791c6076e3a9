"""Training-episode success and return of residual runs, in blocks of env steps.

    python scripts/residual_curve.py RUN_DIR [RUN_DIR ...] [--every 10000]

Reads each run's ``curve.csv`` (one row per finished training episode: env steps, return,
success, training wall time; written by ``motif-rl residual`` at every checkpoint) and prints,
per block of ``--every`` env steps, the episodes that ended in it, their success_once rate
(stochastic SAC actions, training seeds: not the evaluation) and mean return, and the training
minutes at the block's end. Runs stopped early (no report.json) are marked "partial".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from motif_rl.rl.callbacks import read_curve  # noqa: E402


def blocks(rows: list[dict], every: int) -> list[dict]:
    """Per block of ``every`` env steps: end step, episodes, successes, mean return, minutes."""
    out: dict[int, list[dict]] = {}
    for r in rows:
        out.setdefault((r["env_steps"] - 1) // every, []).append(r)
    return [
        {
            "until": (k + 1) * every,
            "episodes": len(b),
            "successes": sum(r["success_once"] for r in b),
            "mean_return": sum(r["episode_return"] for r in b) / len(b),
            "minutes": max(r["train_seconds"] for r in b) / 60,
        }
        for k, b in sorted(out.items())
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="residual run directories")
    ap.add_argument("--every", type=int, default=10_000, help="env steps per block")
    args = ap.parse_args()
    for run in map(Path, args.runs):
        rows = read_curve(run / "curve.csv")
        if not rows:
            print(f"{run}: no curve.csv rows")
            continue
        state = "" if (run / "report.json").is_file() else "  (partial: stopped before its end)"
        print(f"{run}{state}")
        print(f"  {'env steps <=':>12} {'episodes':>9} {'success %':>10} {'return':>8} {'min':>6}")
        for b in blocks(rows, args.every):
            rate = 100.0 * b["successes"] / b["episodes"]
            print(
                f"  {b['until']:>12} {b['episodes']:>9} {rate:>10.1f} {b['mean_return']:>8.1f} "
                f"{b['minutes']:>6.1f}"
            )


if __name__ == "__main__":
    main()
