"""One evaluation from the pairs of several: each robot's pairs taken from the eval dir that ran
them with that robot's settings (e.g. a per-robot ``policy.actor.n_action_steps_by_robot``).

    python scripts/merge_evals.py --out MERGED \
        --take /tmp/k5/eval-nas12=panda,xarm6 --take /tmp/k5/eval-nas16=widowxai \
        --test-time '{"policy.actor.n_action_steps": 12,
                      "policy.actor.n_action_steps_by_robot": {"widowxai": 16}}'

Exact, not an approximation, because a pair's episodes depend only on the policy, the seeds and
that pair's own settings: every source must have evaluated the same checkpoint with the same
episodes and seed (checked). ``--test-time`` is what the merged run's settings amount to; it is
recorded in ``results.json``'s ``metadata.test_time`` next to ``merged_from``. Check one pair
by rerunning it with the merged settings (``motif-rl eval --pairs ROBOT/TASK ...``) and
comparing with ``scripts/paired_test.py``: it must have no discordant episodes.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from motif_rl.eval.resume import rebuild_results
from motif_rl.io import atomic_write_text

IDENTITY_KEYS = ("policy", "episodes", "seed", "obs")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="the merged eval dir (must not exist)")
    ap.add_argument(
        "--take",
        action="append",
        required=True,
        metavar="EVAL_DIR=ROBOT[,ROBOT]",
        help="the robots whose pairs come from EVAL_DIR (repeat per source)",
    )
    ap.add_argument("--test-time", required=True, help="JSON: the merged run's settings")
    args = ap.parse_args()

    out = Path(args.out)
    if out.exists():
        raise SystemExit(f"{out} exists: pick a new --out (nothing is overwritten)")
    test_time = json.loads(args.test_time)
    sources, identity, results = [], None, None
    for spec in args.take:
        src, sep, robots = spec.partition("=")
        if not sep or not robots:
            raise SystemExit(f"--take {spec!r} is not EVAL_DIR=ROBOT[,ROBOT]")
        run = json.loads(Path(src, "eval_run.json").read_text())
        mine = {k: run.get(k) for k in IDENTITY_KEYS}
        if identity is not None and mine != identity:
            raise SystemExit(f"{src} evaluated {mine}, another source {identity}: not mergeable")
        identity = mine
        results = results or json.loads(Path(src, "results.json").read_text())
        sources.append(
            {
                "eval_dir": str(Path(src).resolve()),
                "robots": robots.split(","),
                "test_time": run.get("test_time", {}),
            }
        )
    pairs = out / "pairs"
    pairs.mkdir(parents=True)
    taken: dict[str, str] = {}
    for s in sources:
        for robot in s["robots"]:
            files = sorted(Path(s["eval_dir"], "pairs").glob(f"{robot}__*.json"))
            if not files:
                raise SystemExit(f"{s['eval_dir']} has no pairs of {robot}")
            for f in files:
                if f.name in taken:
                    raise SystemExit(f"{f.name} comes from both {taken[f.name]} and {f.parent}")
                taken[f.name] = str(f.parent)
                shutil.copyfile(f, pairs / f.name)
    metadata = {**results["metadata"], "test_time": test_time, "merged_from": sources}
    allocation = results["allocation"]
    atomic_write_text(
        out / "eval_run.json",
        json.dumps({**identity, "test_time": test_time, "merged_from": sources}, indent=2),
    )
    merged = rebuild_results(out, allocation, metadata)
    print(
        f"[merge] {len(taken)} pairs into {out}: Global {merged['global']:.2f}, "
        f"Transfer {merged['transfer']:.2f}"
    )


if __name__ == "__main__":
    main()
