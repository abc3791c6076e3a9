"""The block ``motif-rl run`` ends with: what was trained, where, the results, the files to open.

    == motif-rl run: quickstart ===================================================
    run dir   runs/quickstart/2891541263   (rerun the same command to resume)
    demos     data/demos  12 min 05 s
    trained   tokenizer  runs/_stages/tokenizer/f89b.../checkpoints/step_00000800  reused
              predictor  runs/_stages/predictor/6288.../checkpoints/step_00001000  5 min 12 s
              policy     runs/_stages/policy/14b1.../checkpoints/step_00001404  1 h 06 min
    results   success %, success_once         Global  Transfer   (10 episodes per pair)
              panda                             85.0     100.0
              ...
              all robots                        61.7      56.7
              cross-embodiment                  61.7      56.7
    report    runs/quickstart/2891541263/eval/results.md
    plots     runs/quickstart/2891541263/eval/pairs.png
    videos    runs/quickstart/2891541263/eval/videos (6 mp4)
    ========================================================================================

Everything comes from ``<run>/run.json`` (the steps ``RecipeRun`` recorded) and
``<run>/eval/results.json`` (docs/results schema: ``global``, ``transfer``, ``per_robot``, ...).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

WIDTH = 88
TRAINED = ("render", "tokenizer", "predictor", "policy", "baseline_dp")


def _duration(seconds) -> str:
    if not isinstance(seconds, (int, float)):
        return ""
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def _pct(value) -> str:
    return "-" if value is None else f"{float(value):.1f}"


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _rows(label: str, lines: list[str]) -> list[str]:
    return [f"{label if i == 0 else '':<9} {line}" for i, line in enumerate(lines)]


def _trained(steps: dict) -> list[str]:
    out = []
    for name in TRAINED:
        step = steps.get(name)
        if not step:
            continue
        how = "reused" if step.get("reused") else _duration(step.get("seconds"))
        out.append(f"{name:<12}{step.get('output', '?')}  {how}".rstrip())
    extra = [n for n, s in steps.items() if n not in TRAINED and n not in ("demos", "eval")]
    out += [f"{n:<12}{steps[n].get('output', '?')}" for n in extra if steps[n]]
    return out


def _results(res: dict) -> list[str]:
    episodes = {p.get("episodes") for p in (res.get("pairs") or {}).values()}
    per = f"{episodes.pop()} episodes per pair" if len(episodes) == 1 else "episodes vary by pair"
    lines = [f"{'success %, success_once':<30}{'Global':>8}{'Transfer':>10}   ({per})"]
    for robot, row in (res.get("per_robot") or {}).items():
        lines.append(f"{robot:<30}{_pct(row.get('global')):>8}{_pct(row.get('transfer')):>10}")
    lines.append(f"{'all robots':<30}{_pct(res.get('global')):>8}{_pct(res.get('transfer')):>10}")
    if "cross_emb_global" in res:
        lines.append(
            f"{'cross-embodiment':<30}{_pct(res.get('cross_emb_global')):>8}"
            f"{_pct(res.get('cross_emb_transfer')):>10}"
        )
    if res.get("complete") is False:
        lines.append(f"INCOMPLETE: not evaluated yet: {', '.join(res.get('missing_pairs', []))}")
    return lines


def run_summary(run_dir: str | Path, record: dict | None = None, results: dict | None = None):
    """The summary block of the run in ``run_dir`` (``record``: its run.json, ``results``: its
    eval/results.json; read from disk when not given)."""
    run_dir = Path(run_dir)
    record = record if record is not None else (_read_json(run_dir / "run.json") or {})
    steps = record.get("steps") or {}
    eval_dir = Path(steps["eval"]["output"]) if steps.get("eval") else run_dir / "eval"
    if results is None and (eval_dir / "results.json").is_file():
        results = _read_json(eval_dir / "results.json")
    title = f"== motif-rl run: {record.get('recipe', run_dir.parent.name)} "
    lines = [title + "=" * max(3, WIDTH - len(title))]
    lines += _rows("run dir", [f"{run_dir}   (rerun the same command to resume)"])
    if steps.get("demos"):
        d = steps["demos"]
        lines += _rows("demos", [f"{d.get('output')}  {_duration(d.get('seconds'))}".rstrip()])
    trained = _trained(steps)
    lines += _rows("trained", trained or ["nothing yet"])
    if results:
        lines += _rows("results", _results(results))
        errors = results.get("errors") or []
        if errors:
            lines += _rows(
                "FAILED",
                [f"{e.get('pair')}: {str(e.get('message', '')).splitlines()[0]}" for e in errors],
            )
        report = eval_dir / "results.md"
        if report.is_file():
            lines += _rows("report", [str(report)])
    elif steps.get("eval"):
        lines += _rows("results", [f"no readable results.json in {eval_dir}"])
    else:
        lines += _rows("results", ["no evaluation in this run (run.eval=false)"])
    plots = sorted(eval_dir.glob("*.png")) if eval_dir.is_dir() else []
    if plots:
        lines += _rows("plots", [str(p) for p in plots])
    videos = sorted((eval_dir / "videos").glob("*.mp4")) if (eval_dir / "videos").is_dir() else []
    if videos:
        lines += _rows("videos", [f"{eval_dir / 'videos'} ({len(videos)} mp4)"])
    lines.append("=" * WIDTH)
    return "\n".join(lines)


def print_run_summary(
    run_dir: str | Path, record: dict | None = None, results: dict | None = None, file=None
) -> None:
    """Print :func:`run_summary` (to stdout unless ``file``)."""
    print(run_summary(run_dir, record, results), file=file or sys.stdout, flush=True)
