"""``results.json`` and ``results.csv``: build, write atomically, read back with checks.

results.json (percent; the top-level keys up to ``pairs`` are the contract in DESIGN.md §7):

    {
      "global": 60.44, "transfer": 54.33, "cross_emb_global": 60.44, "cross_emb_transfer": 54.33,
      "per_robot": {"panda": {"global": 68.67, "transfer": 70.0}, ...},
      "pairs": {"panda/PushCube": {"success_once": 96.0, "success_at_end": 90.0, "episodes": 50,
                                   "few": true, "successes_once": 48, "successes_at_end": 45,
                                   "ci95_once": [86.5, 98.9], "ci95_at_end": [...],
                                   "mean_length": 61.2, "mean_return": 3.1}, ...},
      "at_end": {same aggregate keys, computed from success_at_end},
      "intervals": {"global": [lo, hi], "transfer": [lo, hi]},      # pooled Wilson, success_once
      "allocation": {robot: {task: "few"|"full"}},
      "complete": true, "missing_pairs": [],
      "metadata": {"method": "motif", "shots": 5, ...},               # free-form run facts
      "errors": [{"pair": "...", "seed": 1000003, "message": "..."}],  # pairs that crashed
      "episodes": [{per-episode record}, ...],                          # optional
      "schema": "motif-rl/eval-results", "schema_version": 1
    }
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from motif_rl.eval.metrics import EpisodeOutcome, PairResult, aggregate_results, pooled_interval
from motif_rl.eval.protocol import allocation_pairs, check_pairs, pair_key, validate_allocation
from motif_rl.io import atomic_write_text

SCHEMA = "motif-rl/eval-results"
SCHEMA_VERSION = 1
RESULTS_JSON = "results.json"
RESULTS_CSV = "results.csv"
REQUIRED_KEYS = (
    "global",
    "transfer",
    "cross_emb_global",
    "cross_emb_transfer",
    "per_robot",
    "pairs",
)
REQUIRED_PAIR_KEYS = ("success_once", "success_at_end", "episodes", "few")


class ResultsError(ValueError):
    """A results file that is missing, unreadable or does not follow the schema."""


def dumps_json(obj) -> str:
    """Strict JSON (NaN/inf refused), indented, newline-terminated."""
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"


def build_results(
    pairs: Iterable[PairResult],
    allocation: Mapping[str, Mapping[str, str]],
    metadata: Mapping | None = None,
    episodes: Iterable[EpisodeOutcome] | None = None,
    errors: Iterable[Mapping] | None = None,
    require_complete: bool = False,
) -> dict:
    """The results.json dictionary for the evaluated ``pairs`` of ``allocation``.

    An incomplete evaluation (some pairs not evaluated yet) is allowed unless
    ``require_complete``; its means run over the pairs present and ``complete`` is false.
    """
    allocation = validate_allocation(allocation)
    pairs = list(pairs)
    if not pairs:
        raise ValueError("no evaluated pairs: nothing to report")
    keys = [p.pair for p in pairs]
    if len(set(keys)) != len(keys):
        raise ValueError(f"pair(s) listed twice: {sorted({k for k in keys if keys.count(k) > 1})}")
    check_pairs(allocation, [(p.robot, p.task) for p in pairs])
    for p in pairs:
        if p.few != (allocation[p.robot][p.task] == "few"):
            raise ValueError(
                f"{p.pair}: few={p.few} disagrees with the allocation "
                f"({allocation[p.robot][p.task]})"
            )
    order = {pair_key(r, t): i for i, (r, t) in enumerate(allocation_pairs(allocation))}
    pairs.sort(key=lambda p: order[p.pair])

    once = aggregate_results(pairs, allocation, "success_once", require_complete)
    at_end = aggregate_results(pairs, allocation, "success_at_end", require_complete)
    few = [p for p in pairs if p.few]
    results = {
        **once.to_dict(),
        "pairs": {p.pair: p.to_dict() for p in pairs},
        "at_end": at_end.to_dict(),
        "intervals": {
            "global": _maybe_list(pooled_interval(pairs, "success_once")),
            "transfer": _maybe_list(pooled_interval(few, "success_once")),
        },
        "allocation": allocation,
        "complete": once.complete,
        "missing_pairs": list(once.missing),
        "metadata": dict(metadata or {}),
        "errors": [dict(e) for e in (errors or [])],
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
    }
    if episodes is not None:
        results["episodes"] = [e.to_dict() for e in episodes]
    return results


def write_results(out_dir: str | os.PathLike, results: Mapping) -> tuple[Path, Path]:
    """Write ``results.json`` and ``results.csv`` into ``out_dir`` (atomically)."""
    validate_results(results, source="<results to write>")
    out_dir = Path(out_dir)
    json_path = atomic_write_text(out_dir / RESULTS_JSON, dumps_json(results))
    csv_path = atomic_write_text(out_dir / RESULTS_CSV, results_csv(results))
    return json_path, csv_path


def load_results(path: str | os.PathLike) -> dict:
    """Read a results.json (or the one inside a directory), checking the schema.

    Raises :class:`ResultsError` naming the file for a missing file, bad JSON or a
    missing/ill-typed contract key.
    """
    path = Path(path)
    if path.is_dir():
        path = path / RESULTS_JSON
    if not path.is_file():
        raise ResultsError(f"{path}: no such results file (run `motif-rl eval --out DIR` first)")
    try:
        results = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ResultsError(
            f"{path}: not valid JSON ({err}); delete it and re-run the evaluation"
        ) from err
    validate_results(results, source=str(path))
    return results


def validate_results(results, source: str) -> None:
    """Raise :class:`ResultsError` (naming ``source``) unless ``results`` follows the schema."""
    if not isinstance(results, Mapping):
        raise ResultsError(
            f"{source}: expected a JSON object at the top level, got {type(results).__name__}"
        )
    missing = [k for k in REQUIRED_KEYS if k not in results]
    if missing:
        raise ResultsError(
            f"{source}: missing key(s) {', '.join(missing)} (is this a motif-rl results.json?)"
        )
    for k in ("global", "transfer", "cross_emb_global", "cross_emb_transfer"):
        if not _is_pct_or_none(results[k]):
            raise ResultsError(
                f"{source}: {k!r} must be a percentage in [0, 100] or null, got {results[k]!r}"
            )
    if not isinstance(results["per_robot"], Mapping):
        raise ResultsError(
            f"{source}: 'per_robot' must be an object {{robot: {{global, transfer}}}}"
        )
    for robot, row in results["per_robot"].items():
        if not isinstance(row, Mapping) or not all(
            k in row and _is_pct_or_none(row[k]) for k in ("global", "transfer")
        ):
            raise ResultsError(
                f"{source}: per_robot[{robot!r}] must hold 'global' and 'transfer' percentages"
            )
    if not isinstance(results["pairs"], Mapping) or not results["pairs"]:
        raise ResultsError(
            f"{source}: 'pairs' must be a non-empty object {{'robot/Task': {{...}}}}"
        )
    for key, entry in results["pairs"].items():
        if "/" not in key:
            raise ResultsError(f"{source}: pair name {key!r} is not 'robot/Task'")
        if not isinstance(entry, Mapping):
            raise ResultsError(f"{source}: pairs[{key!r}] must be an object")
        absent = [k for k in REQUIRED_PAIR_KEYS if k not in entry]
        if absent:
            raise ResultsError(f"{source}: pairs[{key!r}] lacks {', '.join(absent)}")
        if not (
            _is_pct_or_none(entry["success_once"]) and _is_pct_or_none(entry["success_at_end"])
        ):
            raise ResultsError(
                f"{source}: pairs[{key!r}] success rates must be percentages in [0, 100]"
            )
        if (
            not isinstance(entry["episodes"], int)
            or isinstance(entry["episodes"], bool)
            or entry["episodes"] <= 0
        ):
            raise ResultsError(
                f"{source}: pairs[{key!r}].episodes must be a positive integer, got "
                f"{entry['episodes']!r}"
            )
        if not isinstance(entry["few"], bool):
            raise ResultsError(f"{source}: pairs[{key!r}].few must be true or false")


def pair_results(results: Mapping) -> list[PairResult]:
    """The :class:`PairResult` objects of a results dictionary, in its order."""
    return [PairResult.from_dict(k, v) for k, v in results["pairs"].items()]


def episode_outcomes(results: Mapping) -> list[EpisodeOutcome]:
    """Per-episode outcomes stored in a results dictionary (empty if none were kept)."""
    return [EpisodeOutcome.from_dict(e) for e in results.get("episodes", [])]


CSV_COLUMNS = (
    "scope",
    "name",
    "robot",
    "task",
    "few",
    "episodes",
    "success_once",
    "success_once_lo",
    "success_once_hi",
    "success_at_end",
    "success_at_end_lo",
    "success_at_end_hi",
    "mean_length",
    "mean_return",
)


def results_csv(results: Mapping) -> str:
    """Long-format CSV: one ``pair`` row per pair, then ``robot`` and ``overall`` rows."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    for key, p in results["pairs"].items():
        robot, _, task = key.partition("/")
        lo, hi = p.get("ci95_once", (None, None))
        lo_e, hi_e = p.get("ci95_at_end", (None, None))
        w.writerow(
            {
                "scope": "pair",
                "name": key,
                "robot": robot,
                "task": task,
                "few": p["few"],
                "episodes": p["episodes"],
                "success_once": _fmt(p["success_once"]),
                "success_once_lo": _fmt(lo),
                "success_once_hi": _fmt(hi),
                "success_at_end": _fmt(p["success_at_end"]),
                "success_at_end_lo": _fmt(lo_e),
                "success_at_end_hi": _fmt(hi_e),
                "mean_length": _fmt(p.get("mean_length")),
                "mean_return": _fmt(p.get("mean_return")),
            }
        )
    at_end = results.get("at_end", {})
    for robot, row in results["per_robot"].items():
        for metric in ("global", "transfer"):
            end_row = at_end.get("per_robot", {}).get(robot, {})
            w.writerow(
                {
                    "scope": "robot",
                    "name": metric,
                    "robot": robot,
                    "success_once": _fmt(row[metric]),
                    "success_at_end": _fmt(end_row.get(metric)),
                }
            )
    intervals = results.get("intervals", {})
    for metric in ("global", "transfer", "cross_emb_global", "cross_emb_transfer"):
        lo, hi = intervals.get(metric) or (None, None)
        w.writerow(
            {
                "scope": "overall",
                "name": metric,
                "success_once": _fmt(results[metric]),
                "success_once_lo": _fmt(lo),
                "success_once_hi": _fmt(hi),
                "success_at_end": _fmt(at_end.get(metric)),
            }
        )
    return buf.getvalue()


def _is_pct_or_none(x) -> bool:
    if x is None:
        return True
    return (
        isinstance(x, (int, float))
        and not isinstance(x, bool)
        and not math.isnan(x)
        and 0.0 <= x <= 100.0
    )


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.4f}"
    return str(x)


def _maybe_list(x):
    return None if x is None else list(x)
