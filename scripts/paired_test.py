"""Paired comparison of two evaluations on the same seeds: exact McNemar test on success_once.

    python scripts/paired_test.py RUN_A/eval RUN_B/eval [--key success_once|success_at_end]
        [--pairs all|few|full]      (few: the Transfer metric's pairs)

Reads every ``<eval>/pairs/*.json`` (the per-episode outcomes ``motif-rl eval`` writes), matches
episodes by (robot, task, seed) and prints the successes of each side, the discordant counts
(episodes only A / only B solves) and the two-sided exact McNemar p-value.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def outcomes(eval_dir: str, pairs: str = "all") -> dict[tuple[str, str, int], dict]:
    out = {}
    for path in sorted(Path(eval_dir, "pairs").glob("*.json")):
        record = json.loads(path.read_text())
        few = bool(record.get("result", {}).get("few"))
        if (pairs == "few" and not few) or (pairs == "full" and few):
            continue
        for e in record.get("episodes", []):
            out[(e["robot"], e["task"], int(e["seed"]))] = e
    if not out:
        raise SystemExit(f"{eval_dir}/pairs holds no episode outcomes: is it a motif-rl eval dir?")
    return out


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value (binomial test of the discordant pairs at 1/2)."""
    n, k = only_a + only_b, min(only_a, only_b)
    return 1.0 if n == 0 else min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", help="evaluation dir A (the 'before')")
    ap.add_argument("b", help="evaluation dir B (the 'after')")
    ap.add_argument("--key", default="success_once", choices=["success_once", "success_at_end"])
    ap.add_argument("--pairs", default="all", choices=["all", "few", "full"])
    args = ap.parse_args()
    a, b = outcomes(args.a, args.pairs), outcomes(args.b, args.pairs)
    common = sorted(set(a) & set(b))
    if not common:
        raise SystemExit("the two evaluations share no (robot, task, seed) episodes")
    sa = sum(bool(a[k][args.key]) for k in common)
    sb = sum(bool(b[k][args.key]) for k in common)
    only_a = sum(bool(a[k][args.key]) and not b[k][args.key] for k in common)
    only_b = sum(bool(b[k][args.key]) and not a[k][args.key] for k in common)
    print(f"episodes paired: {len(common)}  ({args.key}, {args.pairs} pairs)")
    print(f"A: {sa}/{len(common)}  B: {sb}/{len(common)}  only A: {only_a}  only B: {only_b}")
    print(f"exact McNemar p = {mcnemar_exact(only_a, only_b):.2g}")


if __name__ == "__main__":
    main()
