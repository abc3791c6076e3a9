"""``motif-rl demos inspect``: per-pair statistics of a dataset, and a full consistency check."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motif_rl.data.trajectory_check import PairSummary, validate_pair
from motif_rl.data.trajectory_file import MANIFEST, DataFormatError, read_json


def dataset_pairs(root: Path) -> list[tuple[str, str]]:
    """Pairs listed by the manifest plus every ``<robot>/<Task>.json`` found (hidden folders such
    as a generation's ``.scratch-*`` are not pairs)."""
    manifest = root / MANIFEST
    listed = (
        [tuple(key.split("/", 1)) for key in read_json(manifest).get("pairs", {})]
        if manifest.exists()
        else []
    )
    found = sorted(
        (p.parent.name, p.stem) for p in root.glob("*/*.json") if not p.parent.name.startswith(".")
    )
    return list(dict.fromkeys(listed + found))


def inspect_dataset(root: str | Path) -> tuple[list[PairSummary], list[str]]:
    """Validate every pair of dataset ``root``: (summaries of good pairs, problems found)."""
    root = Path(root)
    if not root.is_dir():
        return [], [f"{root}: not a directory"]
    pairs = dataset_pairs(root)
    if not pairs:
        return [], [f"{root}: no {MANIFEST} and no <robot>/<Task>.json files: not a demo dataset"]
    requested = {}
    if (root / MANIFEST).exists():
        requested = {
            k: v.get("requested", 0) for k, v in read_json(root / MANIFEST).get("pairs", {}).items()
        }
    summaries, problems = [], []
    for stale in sorted(root.glob(".scratch-*")):
        print(
            f"[demos] note: {stale} is the scratch folder of a running or killed generation "
            "(not a pair; the next `demos generate` removes it)"
        )
    for robot, task in pairs:
        try:
            s = validate_pair(root, robot, task, full=True)
        except (DataFormatError, KeyError) as err:
            problems.append(str(err.args[0] if isinstance(err, KeyError) else err))
            continue
        summaries.append(s)
        # the manifest's count (rewritten by every generate), else the json's (a first run killed
        # before it wrote the manifest)
        want = requested.get(f"{robot}/{task}") or s.requested
        if s.episodes < want:
            problems.append(
                f"pair {robot}/{task}: partial, {s.episodes}/{want} episodes; rerun the same "
                "`motif-rl demos generate` command to fill it in"
            )
    return summaries, problems


def format_table(summaries: list[PairSummary]) -> str:
    head = (
        f"{'pair':<26} {'episodes':>8} {'len mean':>8} {'min':>4} {'max':>4} {'expert ok':>9} "
        f"{'demos/min':>9} {'size':>8}"
    )
    rows = [head, "-" * len(head)]
    for s in summaries:
        lengths = np.asarray(s.lengths)
        rate = f"{s.success_rate:.0%}" if s.attempts else "n/a"
        speed = f"{60 * s.successes / s.generation_s:.1f}" if s.generation_s > 0 else "n/a"
        rows.append(
            f"{s.robot + '/' + s.task:<26} {s.episodes:>8} {lengths.mean():>8.1f} "
            f"{lengths.min():>4} {lengths.max():>4} {rate + f' ({s.successes}/{s.attempts})':>9} "
            f"{speed:>9} {s.h5_bytes / 2**20:>6.1f}MB"
        )
    return "\n".join(rows)
