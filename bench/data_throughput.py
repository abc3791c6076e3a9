"""Data pipeline throughput: Stage I / Stage III windows per second from the memmapped buffer,
and how much faster a second load of the same dataset is than the first (h5 parse).

Dataset: the synthetic stand-in at paper scale (3 robots x 6 tasks x 50 demos, 60-140
steps), interleaved split with K=10. One CPU thread.
Run: ``.venv/bin/python bench/data_throughput.py``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch


def windows_per_s(sampler, batches: int) -> float:
    for _ in range(5):
        sampler.sample()
    t0 = time.perf_counter()
    for _ in range(batches):
        sampler.sample()
    return batches * sampler.batch_size / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=50, help="demos per pair")
    parser.add_argument("--batches", type=int, default=200, help="batches timed per stage")
    args = parser.parse_args()
    torch.set_num_threads(1)

    from motif_rl.data.buffer import load_demonstrations
    from motif_rl.data.split import SplitSpec
    from motif_rl.data.synthetic import write_synthetic_dataset
    from motif_rl.data.windows import StageIIIWindows, StageIWindows

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        print(f"[bench] writing a synthetic dataset ({args.episodes} demos x 18 pairs)", flush=True)
        write_synthetic_dataset(
            tmp / "demos", episodes_per_pair=args.episodes, min_steps=60, max_steps=140, seed=0
        )
        split = SplitSpec(shots=10, full_demos=args.episodes)
        t0 = time.perf_counter()
        ds = load_demonstrations(tmp / "demos", split, cache_root=tmp / "cache", progress=False)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        ds2 = load_demonstrations(tmp / "demos", split, cache_root=tmp / "cache", progress=False)
        second = time.perf_counter() - t0
        assert not ds.from_cache and ds2.from_cache
        print(
            f"[bench] {ds2.num_episodes} episodes, {len(ds2)} rows; "
            f"first load {first:.2f} s (parse h5), second {second * 1e3:.1f} ms (memmap cache)"
        )

        s1 = StageIWindows(ds2, batch_size=128, window=32, seed=0)
        s3 = StageIIIWindows(ds2, batch_size=64, window=32, action_horizon=16, seed=0)
        w1 = windows_per_s(s1, args.batches)
        w3 = windows_per_s(s3, args.batches)
        print(f"[bench] Stage I  (B=128, H_s=32, KTC):            {w1:,.0f} windows/s")
        print(f"[bench] Stage III (B=64, H_a=16, H_s=32, KTC, norm): {w3:,.0f} windows/s")
        print(f"RESULT stage1_windows_per_s={w1:.0f}")
        print(f"RESULT stage3_windows_per_s={w3:.0f}")
        print(f"RESULT windows_per_s={min(w1, w3):.0f}")
        print(f"RESULT reload_speedup={first / second:.1f}")


if __name__ == "__main__":
    main()
