"""PNG plots (matplotlib, Agg backend): success vs K per method, per-pair bars.

A ``run`` is ``(method_label, shots_or_None, results_dict)`` as in ``tables.py``.
Error bars are 95% Wilson intervals: per pair from its rollouts, for Global/Transfer
the pooled interval stored under ``results["intervals"]`` (rollout noise only).
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from motif_rl.eval.tables import table_axes
from motif_rl.io import atomic_write_bytes

PAPER_SHOTS = (1, 3, 5, 10, 50)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # headless: no display on CPU boxes or CI
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | os.PathLike) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    _pyplot().close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def _yerr(value, ci):
    if value is None or not ci:
        return [[0.0], [0.0]]
    return [[max(0.0, value - ci[0])], [max(0.0, ci[1] - value)]]


def plot_success_vs_k(
    runs: Sequence[tuple[str, int | None, Mapping]], path: str | os.PathLike
) -> Path:
    """Transfer and Global success vs shot count K, one line per method (the teaser figure)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    methods = list(dict.fromkeys(label for label, _, _ in runs))
    shots_seen = sorted({s for _, s, _ in runs if s is not None})
    for ax, metric, title in (
        (axes[0], "transfer", "Transfer (Few pairs)"),
        (axes[1], "global", "Global (all pairs)"),
    ):
        for method in methods:
            pts = sorted(
                (s, r)
                for label, s, r in runs
                if label == method and s is not None and r.get(metric) is not None
            )
            if not pts:
                continue
            xs = [s for s, _ in pts]
            ys = [r[metric] for _, r in pts]
            lo = [
                max(0.0, y - (r.get("intervals", {}).get(metric) or (y, y))[0])
                for y, (_, r) in zip(ys, pts)
            ]
            hi = [
                max(0.0, (r.get("intervals", {}).get(metric) or (y, y))[1] - y)
                for y, (_, r) in zip(ys, pts)
            ]
            ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=method)
        ax.set_xscale("log")
        ticks = sorted(set(PAPER_SHOTS) | set(shots_seen))
        ax.set_xticks(ticks)
        ax.set_xticklabels([str(t) for t in ticks])
        ax.minorticks_off()
        ax.set_xlabel("demonstrations per Few pair (K)")
        ax.set_title(title)
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate (%)")
    if methods:
        axes[1].legend(loc="best", fontsize=8)
    return _save(fig, path)


def plot_pair_bars(
    results: Mapping,
    path: str | os.PathLike,
    metric: str = "success_once",
    title: str | None = None,
) -> Path:
    """Success per pair of one run, with Wilson intervals; Few pairs hatched."""
    return plot_pair_bars_compare([("", None, results)], path, metric=metric, title=title)


def plot_pair_bars_compare(
    runs: Sequence[tuple[str, int | None, Mapping]],
    path: str | os.PathLike,
    metric: str = "success_once",
    title: str | None = None,
) -> Path:
    """Grouped bars: one group per pair, one bar per run; Few pairs hatched."""
    plt = _pyplot()
    robots, tasks = table_axes([r for _, _, r in runs])
    keys = [
        f"{r}/{t}"
        for r in robots
        for t in tasks
        if any(f"{r}/{t}" in res["pairs"] for _, _, res in runs)
    ]
    ci_key = "ci95_once" if metric == "success_once" else "ci95_at_end"
    width = 0.8 / max(1, len(runs))
    fig, ax = plt.subplots(
        figsize=(min(16.0, max(6.0, 0.45 * len(keys) * max(1, len(runs)) ** 0.5 + 2)), 4.5)
    )
    for j, (_, _, res) in enumerate(runs):
        for i, key in enumerate(keys):
            entry = res["pairs"].get(key)
            if entry is None:
                continue
            value = entry[metric]
            ax.bar(
                i - 0.4 + width * (j + 0.5),
                value,
                width,
                yerr=_yerr(value, entry.get(ci_key)),
                capsize=2,
                color=_bar_color(j, entry["few"], single=len(runs) == 1),
                hatch="//" if entry["few"] else None,
                edgecolor="black",
                linewidth=0.5,
            )
    ax.set_xticks(range(len(keys)))
    ax.set_xlim(-0.6, len(keys) - 0.4)
    ax.set_xticklabels(keys, rotation=60, ha="right", fontsize=8)
    ax.set_ylim(0, 118)  # headroom for the legend above the bars
    ax.set_ylabel(f"{metric} (%)")
    ax.set_title(title or f"{metric} per pair (hatched = Few pair), 95% Wilson intervals")
    ax.grid(axis="y", alpha=0.3)
    from matplotlib.patches import Patch

    handles = [
        Patch(facecolor=f"C{j % 10}", edgecolor="black", label=_run_label(label, shots))
        for j, (label, shots, _) in enumerate(runs)
        if label
    ]
    handles += [
        Patch(facecolor="white", edgecolor="black", hatch="//", label="Few pair (K-shot target)"),
        Patch(facecolor="white", edgecolor="black", label="Full pair (50 demos)"),
    ]
    ax.legend(handles=handles, fontsize=7, loc="upper right", ncol=min(4, len(handles)))
    return _save(fig, path)


def _bar_color(run_index: int, few: bool, single: bool) -> str:
    """One colour per run; with a single run, Few and Full pairs get different colours."""
    if single:
        return "C1" if few else "C0"
    return f"C{run_index % 10}"


def _run_label(label: str, shots) -> str:
    return label if shots is None else f"{label} K={shots}"
