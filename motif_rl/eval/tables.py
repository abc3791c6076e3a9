"""Markdown tables in the paper's layouts.

- :func:`detail_table` — Appendix C, Tables 9-13: one block of robot rows per
  (method, shots), task columns, Few cells marked in **bold**, then Global,
  Cross-Emb. Global, Transfer, Cross-Emb. Transfer.
- :func:`summary_table` — Table 1: one row per method, Transfer/Global per shot count.
- :func:`pair_table` — per-pair rates with 95% Wilson intervals and episode counts.

A ``run`` below is ``(method_label, shots_or_None, results_dict)``; results dicts are
what ``results.build_results`` makes (or ``results.load_results`` reads).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

Run = tuple[str, "int | None", Mapping]

FEW_LEGEND = (
    "**Bold** cells are Few pairs (K-shot targets); the others are Full (data.full_demos demos; "
    "the paper: 50). Rates in %; – = not evaluated."
)


def pct(x) -> str:
    """``56.0`` -> ``"56.00"``; ``None`` -> ``"–"``."""
    return "–" if x is None else f"{x:.2f}"


def robot_label(robot: str) -> str:
    """The robot's display name (``"WidowX AI"``) if registered, else its name."""
    try:
        from motif_rl.embodiment import get_embodiment

        return get_embodiment(robot).display_name or robot
    except KeyError:
        return robot


def table_axes(results: Sequence[Mapping]) -> tuple[list[str], list[str]]:
    """Robots (rows) and tasks (columns), in allocation order, over several results."""
    robots: dict[str, None] = {}
    tasks: dict[str, None] = {}
    for res in results:
        alloc = res.get("allocation") or {}
        for robot, row in alloc.items():
            robots.setdefault(robot)
            for task in row:
                tasks.setdefault(task)
        for key in res["pairs"]:
            robot, _, task = key.partition("/")
            robots.setdefault(robot)
            tasks.setdefault(task)
    return list(robots), list(tasks)


def _few(res: Mapping, robot: str, task: str) -> bool:
    entry = res["pairs"].get(f"{robot}/{task}")
    if entry is not None:
        return bool(entry["few"])
    return (res.get("allocation") or {}).get(robot, {}).get(task) == "few"


def _metric_view(res: Mapping, metric: str) -> Mapping:
    """The aggregate keys for ``success_once`` (top level) or ``success_at_end`` (``at_end``)."""
    if metric == "success_once":
        return res
    if metric == "success_at_end":
        return res.get("at_end") or {}
    raise ValueError(f"unknown metric {metric!r}")


def detail_table(runs: Sequence[Run], metric: str = "success_once") -> str:
    """Tables 9-13 layout for one or more runs (rows: method x shots x robot)."""
    robots, tasks = table_axes([r for _, _, r in runs])
    head = [
        "Method",
        "Shots",
        "Robot",
        *tasks,
        "Global",
        "Cross-Emb. Global",
        "Transfer",
        "Cross-Emb. Transfer",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, shots, res in runs:
        agg = _metric_view(res, metric)
        per_robot = agg.get("per_robot", {})
        for i, robot in enumerate(robots):
            cells = []
            for task in tasks:
                entry = res["pairs"].get(f"{robot}/{task}")
                text = pct(None if entry is None else entry[metric])
                cells.append(
                    f"**{text}**" if _few(res, robot, task) and entry is not None else text
                )
            row = per_robot.get(robot, {})
            first = i == 0
            lines.append(
                "| "
                + " | ".join(
                    [
                        label if first else "",
                        _shots(shots) if first else "",
                        robot_label(robot),
                        *cells,
                        pct(row.get("global")),
                        pct(agg.get("cross_emb_global")) if first else "",
                        pct(row.get("transfer")),
                        pct(agg.get("cross_emb_transfer")) if first else "",
                    ]
                )
                + " |"
            )
    return "\n".join(lines) + "\n"


def summary_table(runs: Sequence[Run], metric: str = "success_once") -> str:
    """Table 1 layout: a row per method; Transfer and Global columns per shot count."""
    shots_list = sorted({s for _, s, _ in runs if s is not None}) + (
        [None] if any(s is None for _, s, _ in runs) else []
    )
    methods = list(dict.fromkeys(label for label, _, _ in runs))
    head = ["Method"] + [
        f"{_shots(s)}-Shot {name}" for s in shots_list for name in ("Transfer", "Global")
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    table = {(label, s): _metric_view(res, metric) for label, s, res in runs}
    for method in methods:
        cells = []
        for s in shots_list:
            agg = table.get((method, s), {})
            cells += [pct(agg.get("transfer")), pct(agg.get("global"))]
        lines.append("| " + " | ".join([method, *cells]) + " |")
    return "\n".join(lines) + "\n"


def pair_table(res: Mapping) -> str:
    """Per-pair rates with 95% Wilson intervals, episode counts and mean lengths."""
    head = [
        "Pair",
        "Split",
        "Episodes",
        "success_once [95% CI]",
        "success_at_end [95% CI]",
        "Mean length",
        "Mean return",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, p in res["pairs"].items():
        lines.append(
            "| "
            + " | ".join(
                [
                    key,
                    "Few" if p["few"] else "Full",
                    str(p["episodes"]),
                    _with_ci(p["success_once"], p.get("ci95_once")),
                    _with_ci(p["success_at_end"], p.get("ci95_at_end")),
                    _num(p.get("mean_length"), 1),
                    _num(p.get("mean_return"), 3),
                ]
            )
            + " |"
        )
    return "\n".join(lines) + "\n"


def run_report_markdown(res: Mapping, title: str = "Evaluation results") -> str:
    """The ``results.md`` of one evaluation: headline numbers, the paper-layout table, per-pair
    detail."""
    meta = res.get("metadata", {})
    label = str(meta.get("method", "policy"))
    shots = meta.get("shots")
    ci = res.get("intervals", {})
    out = [f"# {title}", ""]
    facts = ", ".join(f"{k}={v}" for k, v in meta.items() if isinstance(v, (str, int, float, bool)))
    settings = meta.get("test_time")
    if isinstance(settings, Mapping) and settings:  # motif-rl eval ... KEY=VALUE
        given = " ".join(f"{k}={v}" for k, v in settings.items())
        facts = f"{facts}; test-time settings: {given}" if facts else f"test-time settings: {given}"
    if facts:
        out += [f"Run: {facts}", ""]
    if not res.get("complete", True):
        out += [
            f"**Incomplete**: not evaluated yet: {', '.join(res.get('missing_pairs', []))}. Means "
            "run over the pairs present.",
            "",
        ]
    out += [
        f"- Global: {pct(res['global'])}{_ci_text(ci.get('global'))}",
        f"- Transfer: {pct(res['transfer'])}{_ci_text(ci.get('transfer'))}",
        f"- Cross-Emb. Global: {pct(res['cross_emb_global'])}; Cross-Emb. Transfer: "
        f"{pct(res['cross_emb_transfer'])}",
        "",
        "## Success rate (success_once, the paper's criterion)",
        "",
        detail_table([(label, shots, res)], "success_once"),
        "## Success at the episode's end (success_at_end)",
        "",
        detail_table([(label, shots, res)], "success_at_end"),
        FEW_LEGEND,
        "",
        "## Per pair",
        "",
        pair_table(res),
    ]
    errors = res.get("errors") or []
    if errors:
        out += ["## Pairs whose environment failed", ""]
        out += [f"- {e.get('pair')} (seed {e.get('seed')}): {e.get('message')}" for e in errors]
        out.append("")
    return "\n".join(out)


def _shots(s) -> str:
    return "?" if s is None else str(s)


def _with_ci(rate, ci) -> str:
    return pct(rate) if not ci else f"{pct(rate)} [{ci[0]:.1f}, {ci[1]:.1f}]"


def _ci_text(ci) -> str:
    return "" if not ci else f" (95% CI {ci[0]:.1f}-{ci[1]:.1f}, pooled Wilson)"


def _num(x, digits: int) -> str:
    return "–" if x is None else f"{x:.{digits}f}"
