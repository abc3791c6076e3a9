"""Benchmark: expert demonstrations per minute, per (robot, task) pair, on one core.

Generates ``--num`` demos of each pair into a temp dir (one process, one torch thread),
timing each pair end to end (env start included). Prints a table, then ``RESULT`` lines:
the overall rate, the slowest pair's rate, the lowest expert success rate, and the
projected wall time of the full 18 x 50 set with two worker processes (2 cores).

    .venv/bin/python bench/demo_generation.py --num 5
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="panda,xarm6,widowxai")
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--num", type=int, default=5, help="demos per pair")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)

    from motif_rl.data.trajectory_check import validate_pair
    from motif_rl.demos.record import PairGenerationError, record_pair
    from motif_rl.envs.spec import list_tasks

    robots = args.robots.split(",")
    tasks = list_tasks() if args.tasks == "all" else args.tasks.split(",")
    rows, total_demos, total_s = [], 0, 0.0
    with tempfile.TemporaryDirectory() as out:
        for robot in robots:
            for task in tasks:
                t0 = time.perf_counter()
                try:
                    record_pair(out, robot, task, args.num, args.seed)
                except PairGenerationError as err:
                    print(f"warning: {err}")
                wall = time.perf_counter() - t0
                s = validate_pair(out, robot, task, full=False)
                rate = 60 * s.episodes / wall
                rows.append((f"{robot}/{task}", s.episodes, s.success_rate, rate))
                total_demos += s.episodes
                total_s += wall
                print(
                    f"{robot + '/' + task:<26} demos={s.episodes:>3} "
                    f"expert_success={s.success_rate:6.1%} demos_per_min={rate:7.1f}",
                    flush=True,
                )
    overall = 60 * total_demos / total_s
    print(f"RESULT demos_per_min={overall:.1f}")
    print(f"RESULT slowest_pair_demos_per_min={min(r[3] for r in rows):.1f}")
    print(f"RESULT min_expert_success_pct={100 * min(r[2] for r in rows):.1f}")
    print(f"RESULT projected_full_set_min_2workers={18 * 50 / overall / 2:.1f}")


if __name__ == "__main__":
    main()
