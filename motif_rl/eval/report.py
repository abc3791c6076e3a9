"""Report files of one evaluation, and the merge of several runs (``motif-rl report``).

One run (written by the eval runner into its --out dir)::

    results.json  results.csv  results.md  pairs.png

Several runs (``motif-rl report RUN_DIR ... --out DIR``), each identified by its
method and shot count K, read from its results.json ``metadata`` (``method``,
``shots``) or, failing that, its ``manifest.json`` (``method``; ``shots`` or
``split.shots``), else the folder name and "?"::

    comparison.md    Table 1 layout (Transfer/Global per K) + Tables 9-13 layout
    comparison.csv   one row per (method, shots, metric)
    comparison.json  the same numbers, machine-readable, with the source dirs
    success_vs_k.png Transfer and Global vs K per method, 95% intervals
    pairs_K<k>.png   per-pair bars of every method at shot count k
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from motif_rl.eval.results import (
    RESULTS_JSON,
    ResultsError,
    dumps_json,
    load_results,
    write_results,
)
from motif_rl.eval.tables import FEW_LEGEND, detail_table, run_report_markdown, summary_table
from motif_rl.io import atomic_write_text

MANIFEST = "manifest.json"


@dataclass(frozen=True)
class RunResults:
    """One evaluated run in a comparison."""

    # The folder it was read from.
    path: Path
    # Method label (e.g. "motif", "dp", "no_motif").
    method: str
    # Shot count K of its Few pairs, or None if unknown.
    shots: int | None
    # The parsed results.json.
    results: dict

    def as_run(self) -> tuple[str, int | None, dict]:
        return self.method, self.shots, self.results


def write_run_report(
    out_dir: str | os.PathLike, results: Mapping, plots: bool = True
) -> list[Path]:
    """Write results.json, results.csv, results.md (and pairs.png) for one evaluation."""
    out_dir = Path(out_dir)
    written = list(write_results(out_dir, results))
    written.append(atomic_write_text(out_dir / "results.md", run_report_markdown(results)))
    if plots:
        from motif_rl.eval.plots import plot_pair_bars

        meta = results.get("metadata", {})
        title = f"{meta.get('method', 'policy')}" + (
            f" K={meta['shots']}" if meta.get("shots") is not None else ""
        )
        written.append(
            plot_pair_bars(
                results,
                out_dir / "pairs.png",
                title=f"{title}: success_once per pair (hatched = Few)",
            )
        )
    return written


def find_results_file(run_dir: str | os.PathLike) -> Path:
    """``RUN_DIR/results.json`` or ``RUN_DIR/eval/results.json`` (or the file itself)."""
    run_dir = Path(run_dir)
    if run_dir.is_file():
        return run_dir
    for candidate in (run_dir / RESULTS_JSON, run_dir / "eval" / RESULTS_JSON):
        if candidate.is_file():
            return candidate
    if not run_dir.exists():
        raise ResultsError(f"{run_dir}: no such run directory")
    raise ResultsError(
        f"{run_dir}: no {RESULTS_JSON} in it (nor in {run_dir / 'eval'}); run `motif-rl eval --out "
        f"{run_dir}` first"
    )


def load_run(run_dir: str | os.PathLike) -> RunResults:
    """Read a run's results.json and work out its method and shot count."""
    path = find_results_file(run_dir)
    results = load_results(path)
    meta = results.get("metadata") or {}
    manifest = _read_manifest(path.parent) or _read_manifest(path.parent.parent) or {}
    method = meta.get("method") or manifest.get("method") or _default_method(path)
    split = manifest.get("split") if isinstance(manifest.get("split"), dict) else {}
    shots = meta.get("shots", manifest.get("shots", manifest.get("k", split.get("shots"))))
    if shots is not None:
        try:
            shots = int(shots)
        except (TypeError, ValueError):
            raise ResultsError(f"{path}: shot count {shots!r} is not an integer") from None
    return RunResults(path=path.parent, method=str(method), shots=shots, results=results)


def merge_runs(
    run_dirs: Sequence[str | os.PathLike], out_dir: str | os.PathLike, plots: bool = True
) -> list[Path]:
    """Combine several runs into one comparison table + plots under ``out_dir``."""
    if not run_dirs:
        raise ValueError("report needs at least one RUN_DIR")
    runs = _disambiguate([load_run(d) for d in run_dirs])
    runs.sort(key=lambda r: (r.method, -1 if r.shots is None else r.shots))
    out_dir = Path(out_dir)
    as_runs = [r.as_run() for r in runs]
    md = [
        "# Comparison",
        "",
        "Sources: "
        + ", ".join(
            f"{r.method} K={r.shots if r.shots is not None else '?'} ({r.path})" for r in runs
        ),
        "",
        "## Transfer and Global per shot count (success_once, %)",
        "",
        summary_table(as_runs),
        "## Per pair (the layout of the paper's Tables 9-13)",
        "",
        detail_table(as_runs),
        FEW_LEGEND,
        "",
    ]
    incomplete = [r for r in runs if not r.results.get("complete", True)]
    if incomplete:
        md += [
            "Incomplete runs (means over the pairs present): "
            + ", ".join(f"{r.method} K={r.shots} ({r.path})" for r in incomplete),
            "",
        ]
    written = [
        atomic_write_text(out_dir / "comparison.md", "\n".join(md)),
        atomic_write_text(out_dir / "comparison.csv", _comparison_csv(runs)),
        atomic_write_text(out_dir / "comparison.json", dumps_json(_comparison_json(runs))),
    ]
    if plots:
        from motif_rl.eval.plots import plot_pair_bars_compare, plot_success_vs_k

        written.append(plot_success_vs_k(as_runs, out_dir / "success_vs_k.png"))
        for shots in sorted({r.shots for r in runs}, key=lambda s: -1 if s is None else s):
            group = [r.as_run() for r in runs if r.shots == shots]
            name = f"pairs_K{shots}.png" if shots is not None else "pairs_Kunknown.png"
            written.append(
                plot_pair_bars_compare(
                    group,
                    out_dir / name,
                    title=(
                        f"success_once per pair, K={shots if shots is not None else '?'} "
                        "(hatched = Few)"
                    ),
                )
            )
    return written


_METRICS = ("global", "transfer", "cross_emb_global", "cross_emb_transfer")


def _comparison_csv(runs: Sequence[RunResults]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        [
            "method",
            "shots",
            "metric",
            "success_once",
            "ci95_lo",
            "ci95_hi",
            "success_at_end",
            "complete",
            "source",
        ]
    )
    for r in runs:
        res = r.results
        intervals = res.get("intervals", {})
        for m in _METRICS:
            lo, hi = intervals.get(m) or ("", "")
            w.writerow(
                [
                    r.method,
                    "" if r.shots is None else r.shots,
                    m,
                    _f(res[m]),
                    _f(lo),
                    _f(hi),
                    _f((res.get("at_end") or {}).get(m)),
                    res.get("complete", True),
                    str(r.path),
                ]
            )
    return buf.getvalue()


def _comparison_json(runs: Sequence[RunResults]) -> dict:
    return {
        "runs": [
            {
                "method": r.method,
                "shots": r.shots,
                "source": str(r.path),
                **{m: r.results[m] for m in _METRICS},
                "per_robot": r.results["per_robot"],
                "intervals": r.results.get("intervals", {}),
                "complete": r.results.get("complete", True),
                "pairs": {
                    k: {
                        "success_once": v["success_once"],
                        "success_at_end": v["success_at_end"],
                        "episodes": v["episodes"],
                        "few": v["few"],
                    }
                    for k, v in r.results["pairs"].items()
                },
            }
            for r in runs
        ]
    }


def _disambiguate(runs: list[RunResults]) -> list[RunResults]:
    """Two runs with the same (method, shots) get their folder name appended to the method."""
    seen: dict[tuple[str, int | None], int] = {}
    for r in runs:
        seen[(r.method, r.shots)] = seen.get((r.method, r.shots), 0) + 1
    return [
        RunResults(r.path, f"{r.method} ({r.path.name})", r.shots, r.results)
        if seen[(r.method, r.shots)] > 1
        else r
        for r in runs
    ]


def _read_manifest(folder: Path) -> dict | None:
    path = folder / MANIFEST
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ResultsError(f"{path}: not valid JSON ({err})") from err
    return data if isinstance(data, dict) else None


def _default_method(results_path: Path) -> str:
    folder = results_path.parent
    if folder.name == "eval":
        folder = folder.parent
    return folder.name


def _f(x) -> str:
    if x is None or x == "":
        return ""
    return f"{x:.4f}" if isinstance(x, float) else str(x)
