"""Resumable evaluation output: one file per finished pair, never overwritten.

Layout of an evaluation output dir (the eval runner writes it pair by pair)::

    OUT/
      eval_run.json                 identity of the run (policy, episodes, seed, ...)
      pairs/<robot>__<Task>.json    a finished pair: its PairResult and episode outcomes
      errors/<robot>__<Task>.json   a pair whose env crashed (pair, seed, message); retried on
                                    resume
      results.json, results.csv     rebuilt from pairs/ after every pair (see results.py)

A second evaluation into the same dir with the same identity resumes: finished pairs
are loaded, not re-run. A different identity is refused unless ``overwrite=True``. An error
file of a pair that has a finished result (a concurrent run lost the race to finish it) is
stale and is removed when the dir is claimed or read.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path

from motif_rl.eval.metrics import EpisodeOutcome, PairResult, summarize_pair
from motif_rl.eval.protocol import pair_key
from motif_rl.eval.results import RESULTS_CSV, RESULTS_JSON, ResultsError, dumps_json
from motif_rl.io import atomic_write_text

RUN_FILE = "eval_run.json"
PAIRS_DIR = "pairs"
ERRORS_DIR = "errors"


class OutputDirInUse(RuntimeError):
    """The output dir holds the results of a different evaluation run."""


def pair_filename(robot: str, task: str) -> str:
    return f"{robot}__{task}.json"


def claim_output_dir(
    out_dir: str | os.PathLike, identity: Mapping, overwrite: bool = False
) -> bool:
    """Prepare ``out_dir`` for the run described by ``identity`` (JSON-able facts).

    Returns True when it resumes an earlier run with the same identity, False for a
    fresh dir. Raises :class:`OutputDirInUse` when the dir holds another run's results,
    unless ``overwrite`` (then that run's pair, error and results files are deleted).
    """
    out_dir = Path(out_dir)
    identity = json.loads(dumps_json(dict(identity)))  # normalise (tuples -> lists, ...)
    run_file = out_dir / RUN_FILE
    has_results = (out_dir / PAIRS_DIR).is_dir() or (out_dir / RESULTS_JSON).is_file()
    if run_file.is_file():
        previous = _read_json(run_file)
        if previous == identity:
            clear_stale_errors(out_dir)
            return True
        if not overwrite:
            raise OutputDirInUse(
                f"{out_dir} holds results of another evaluation run ({_diff(previous, identity)}); "
                "choose another --out or pass --overwrite to replace them"
            )
    elif has_results and not overwrite:
        raise OutputDirInUse(
            f"{out_dir} already holds evaluation results of an unknown run; choose another --out "
            "or pass --overwrite"
        )
    if overwrite:
        for sub in (PAIRS_DIR, ERRORS_DIR):
            shutil.rmtree(out_dir / sub, ignore_errors=True)
        for name in (RESULTS_JSON, RESULTS_CSV):
            (out_dir / name).unlink(missing_ok=True)
    atomic_write_text(run_file, dumps_json(identity))
    return False


def clear_stale_errors(out_dir: str | os.PathLike) -> list[str]:
    """Remove ``errors/<pair>.json`` of every pair that has a finished ``pairs/<pair>.json``;
    returns the file names removed."""
    errors, pairs = Path(out_dir) / ERRORS_DIR, Path(out_dir) / PAIRS_DIR
    if not errors.is_dir():
        return []
    stale = [p for p in sorted(errors.glob("*.json")) if (pairs / p.name).is_file()]
    for path in stale:
        path.unlink(missing_ok=True)
    return [p.name for p in stale]


def save_pair(
    out_dir: str | os.PathLike, episodes: Iterable[EpisodeOutcome], few: bool
) -> PairResult:
    """Record a finished pair (all its episodes); refuse if that pair is already finished."""
    episodes = list(episodes)
    result = summarize_pair(episodes, few)
    path = Path(out_dir) / PAIRS_DIR / pair_filename(result.robot, result.task)
    payload = {
        "pair": result.pair,
        "result": result.to_dict(),
        "episodes": [e.to_dict() for e in episodes],
    }
    _write_new(path, dumps_json(payload))
    (Path(out_dir) / ERRORS_DIR / pair_filename(result.robot, result.task)).unlink(missing_ok=True)
    return result


def save_pair_error(
    out_dir: str | os.PathLike, robot: str, task: str, seed: int | None, message: str
) -> dict:
    """Record that a pair's env crashed or hung (it stays unfinished and is retried on resume)."""
    entry = {"pair": pair_key(robot, task), "seed": seed, "message": str(message)}
    atomic_write_text(Path(out_dir) / ERRORS_DIR / pair_filename(robot, task), dumps_json(entry))
    return entry


def finished_pairs(
    out_dir: str | os.PathLike,
) -> dict[str, tuple[PairResult, list[EpisodeOutcome]]]:
    """``{"robot/Task": (PairResult, episodes)}`` for every finished pair in ``out_dir``."""
    folder = Path(out_dir) / PAIRS_DIR
    done: dict[str, tuple[PairResult, list[EpisodeOutcome]]] = {}
    if not folder.is_dir():
        return done
    for path in sorted(folder.glob("*.json")):
        data = _read_json(path)
        try:
            result = PairResult.from_dict(data["pair"], data["result"])
            episodes = [EpisodeOutcome.from_dict(e) for e in data["episodes"]]
        except (KeyError, TypeError, ValueError) as err:
            raise ResultsError(
                f"{path}: not a finished-pair file ({err}); delete it to re-run that pair"
            ) from err
        if path.name != pair_filename(result.robot, result.task):
            raise ResultsError(
                f"{path}: holds pair {result.pair}, which does not match its file name"
            )
        done[result.pair] = (result, episodes)
    return done


def pair_errors(out_dir: str | os.PathLike) -> list[dict]:
    """Error entries of pairs whose env crashed (and that have not finished since)."""
    folder, done = Path(out_dir) / ERRORS_DIR, Path(out_dir) / PAIRS_DIR
    if not folder.is_dir():
        return []
    return [_read_json(p) for p in sorted(folder.glob("*.json")) if not (done / p.name).is_file()]


def pending_pairs(
    out_dir: str | os.PathLike, pairs: Iterable[tuple[str, str]]
) -> list[tuple[str, str]]:
    """The ``pairs`` not finished yet in ``out_dir`` (in the given order)."""
    done = finished_pairs(out_dir)
    return [(r, t) for r, t in pairs if pair_key(r, t) not in done]


def _write_new(path: Path, text: str) -> None:
    """Atomically create ``path``; FileExistsError if it exists (finished results are never
    replaced)."""
    if path.exists():
        raise FileExistsError(
            f"{path} already exists: that pair is finished and its results are kept"
        )
    tmp = atomic_write_text(path.with_name(f".{path.name}.new"), text)
    try:
        os.link(tmp, path)  # atomic, and fails if ``path`` appeared meanwhile
    except FileExistsError:
        raise FileExistsError(
            f"{path} already exists: that pair is finished and its results are kept"
        ) from None
    except OSError:  # a filesystem without hard links: checked above, replace is still atomic
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ResultsError(f"{path}: not valid JSON ({err}); delete it to re-run") from err


def _diff(previous, identity) -> str:
    if not isinstance(previous, Mapping):
        return "unreadable identity"
    keys = sorted(set(previous) | set(identity))
    changed = [
        f"{k}: {previous.get(k)!r} -> {identity.get(k)!r}"
        for k in keys
        if previous.get(k) != identity.get(k)
    ]
    return "; ".join(changed[:4]) or "different identity"


def rebuild_results(
    out_dir: str | os.PathLike,
    allocation: Mapping[str, Mapping[str, str]],
    metadata: Mapping | None = None,
    include_episodes: bool = True,
) -> dict:
    """Rebuild and write ``results.json``/``results.csv`` from the finished pairs in ``out_dir``."""
    from motif_rl.eval.results import build_results, write_results

    done = finished_pairs(out_dir)
    if not done:
        raise ResultsError(f"{out_dir}: no finished pairs under {PAIRS_DIR}/ yet")
    episodes = [e for _, eps in done.values() for e in eps] if include_episodes else None
    results = build_results(
        [r for r, _ in done.values()],
        allocation,
        metadata=metadata,
        episodes=episodes,
        errors=pair_errors(out_dir),
    )
    write_results(out_dir, results)
    return results
