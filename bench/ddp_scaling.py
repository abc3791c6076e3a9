"""DDP scaling on CPU: Stage I training samples/s with 1 and 2 gloo ranks (torchrun).

    .venv/bin/python bench/ddp_scaling.py [--steps 40] [--batch 64] [--ranks 1,2]

For each rank count N, runs ``torchrun --standalone --nproc-per-node N`` on this file in worker
mode: the real Stage I loop (``train_tokenizer``) on the synthetic dataset
(``data.source=synthetic``, 18 pairs x 10 demos) at the cpu preset's model size, one torch thread
per rank, ``--batch`` windows per rank (weak scaling: N ranks train N x batch windows per step).
The figure is the loop's own ``train/windows_per_s`` at its last step (windows of all ranks /
seconds since the loop started; validation and checkpoints come after it). Ends with ``RESULT``
lines: ``ddp_samples_per_s_<N>`` and ``ddp_speedup`` (largest N over 1 rank).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

RECIPE = """base: cpu
name: ddp-bench
data:
  source: synthetic
  full_demos: 10
  shots: 10
  val_fraction: 0.1
"""


def worker(out: str, steps: int, batch: int) -> None:
    """One rank of the torchrun job: the Stage I loop for ``steps`` steps."""
    import torch

    torch.set_num_threads(1)
    from motif_rl.config import load_recipe
    from motif_rl.distributed import shutdown
    from motif_rl.train.tokenizer import train_tokenizer

    overrides = [
        f"tokenizer.train.batch_size={batch}",
        f"tokenizer.train.max_steps={steps}",
        f"tokenizer.train.log_every={steps}",
        "tokenizer.train.val_batches=1",
        "tokenizer.train.num_threads=1",
    ]
    train_tokenizer(
        load_recipe(str(Path(out) / "recipe.yaml"), overrides), Path(out) / "run", progress=False
    )
    shutdown()


def last_windows_per_s(run: Path) -> float:
    rows = [line.split(",") for line in (run / "metrics.csv").read_text().splitlines()[1:]]
    return [float(v) for _, name, v in rows if name == "train/windows_per_s"][-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40, help="optimiser steps per run")
    parser.add_argument("--batch", type=int, default=64, help="windows per rank per step")
    parser.add_argument("--ranks", default="1,2", help="rank counts to run, comma-separated")
    parser.add_argument(
        "--worker", nargs=3, metavar=("OUT", "STEPS", "BATCH"), help=argparse.SUPPRESS
    )
    args = parser.parse_args()
    if args.worker:
        worker(args.worker[0], int(args.worker[1]), int(args.worker[2]))
        return

    ranks = [int(r) for r in args.ranks.split(",")]
    load = os.getloadavg()[0]
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "MOTIF_HOME": str(Path(tmp) / "home"), "OMP_NUM_THREADS": "1"}
        for n in ranks:
            out = Path(tmp) / f"n{n}"
            out.mkdir()
            (out / "recipe.yaml").write_text(RECIPE)
            cmd = [
                sys.executable,
                "-m",
                "torch.distributed.run",
                "--standalone",
                f"--nproc-per-node={n}",
                __file__,
                "--worker",
                str(out),
                str(args.steps),
                str(args.batch),
            ]
            print(
                f"[bench] {n} rank(s): {args.steps} steps x {args.batch} windows per rank",
                flush=True,
            )
            subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
            rates[n] = last_windows_per_s(out / "run")
            print(f"[bench] {n} rank(s): {rates[n]:,.0f} windows/s (all ranks)", flush=True)
    print(f"[bench] load average at the start: {load:.1f} on {os.cpu_count()} cores")
    for n in ranks:
        print(f"RESULT ddp_samples_per_s_{n}={rates[n]:.0f}")
    if 1 in rates and len(ranks) > 1:
        print(f"RESULT ddp_speedup={rates[max(ranks)] / rates[1]:.2f}")


if __name__ == "__main__":
    main()
