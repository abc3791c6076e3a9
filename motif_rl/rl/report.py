"""Before/after report of a residual run: report.json, report.md and learning_curve.png."""

from __future__ import annotations

from pathlib import Path

from motif_rl.config.overrides import to_dict
from motif_rl.io import atomic_output, atomic_write_json, atomic_write_text


def _pair_summary(results: dict | None, key: str) -> dict | None:
    if results is None:
        return None
    p = results["pairs"].get(key)
    if p is None:
        return None
    return {
        k: p.get(k)
        for k in (
            "success_once",
            "success_at_end",
            "episodes",
            "ci95_once",
            "ci95_at_end",
            "mean_return",
            "mean_length",
        )
    }


def rolling_mean(values: list[float], window: int) -> list[float]:
    """Trailing mean over the last ``window`` values (fewer at the start)."""
    out, total = [], 0.0
    for i, v in enumerate(values):
        total += v
        if i >= window:
            total -= values[i - window]
        out.append(total / min(i + 1, window))
    return out


def plot_learning_curve(
    path: Path,
    rows: list[dict],
    before: dict | None,
    after: dict | None,
    title: str,
    window: int = 20,
) -> Path | None:
    """success_once (rolling mean, %) and return vs env steps; dashed lines: evaluated SR
    before/after."""
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["env_steps"] for r in rows]
    minutes = [r.get("train_seconds", float("nan")) / 60 for r in rows]
    timed = all(m == m for m in minutes)  # no NaN: every row has its wall time
    fig, axes = plt.subplots(1, 3 if timed else 2, figsize=(15 if timed else 10, 3.8))
    ax_s, ax_r = axes[0], axes[1]
    ax_s.plot(
        steps,
        [100 * v for v in rolling_mean([r["success_once"] for r in rows], window)],
        label=f"training episodes (mean of {window})",
    )
    for res, name, style in ((before, "eval before", "--"), (after, "eval after", ":")):
        if res is not None:
            ax_s.axhline(
                res["success_once"],
                linestyle=style,
                color="gray" if name == "eval before" else "black",
                label=f"{name}: {res['success_once']:.0f}%",
            )
    ax_s.set(xlabel="env steps", ylabel="success_once (%)", ylim=(-2, 102), title="success")
    ax_s.legend(fontsize=8)
    ax_r.plot(steps, [r["episode_return"] for r in rows], alpha=0.3, label="episode")
    ax_r.plot(
        steps, rolling_mean([r["episode_return"] for r in rows], window), label=f"mean of {window}"
    )
    ax_r.set(xlabel="env steps", ylabel="episode return", title="return")
    ax_r.legend(fontsize=8)
    if timed:
        ax_t = axes[2]
        ax_t.plot(
            minutes,
            [100 * v for v in rolling_mean([r["success_once"] for r in rows], window)],
            label=f"training episodes (mean of {window})",
        )
        ax_t.set(
            xlabel="training wall time (min)",
            ylabel="success_once (%)",
            ylim=(-2, 102),
            title="success vs wall time",
        )
        ax_t.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_output(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def settings_text(settings: dict | None) -> str:
    """``" with policy.actor.n_action_steps=12"`` for a base's test-time settings ("" for
    none)."""
    return " with " + " ".join(f"{k}={v}" for k, v in settings.items()) if settings else ""


def report_markdown(report: dict) -> str:
    lines = [
        f"# Residual RL: {report['pair']}",
        "",
        f"base policy `{report['base_policy']}`{settings_text(report.get('base_test_time'))}, "
        f"{report['algo'].upper()}, "
        f"{report['env_steps']} env steps in {report['train_seconds'] / 60:.1f} min; "
        f"refined policy `{report['policy_checkpoint']}`",
        "",
    ]
    lines += [
        "| policy | success_once % (95% CI) | success_at_end % (95% CI) | mean return | episodes |",
        "|---|---|---|---|---|",
    ]
    for name in ("before", "after"):
        r = report.get(name)
        if r is None:
            lines.append(f"| {name} | not evaluated | | | |")
            continue
        ci, ce = r["ci95_once"], r["ci95_at_end"]
        ret = "" if r["mean_return"] is None else f"{r['mean_return']:.2f}"
        lines.append(
            f"| {name} | {r['success_once']:.1f} ({ci[0]:.1f}-{ci[1]:.1f}) "
            f"| {r['success_at_end']:.1f} ({ce[0]:.1f}-{ce[1]:.1f}) | {ret} | {r['episodes']} |"
        )
    if report.get("delta_success_once") is not None:
        lines += ["", f"change in success_once: {report['delta_success_once']:+.1f} points"]
    lines += [
        "",
        f"training episodes: {report['training_episodes']}; curve: learning_curve.png (curve.csv)",
        "",
    ]
    return "\n".join(lines)


def write_report(
    root: Path,
    cfg,
    before: dict | None,
    after: dict | None,
    rows: list[dict],
    *,
    env_steps: int,
    train_seconds: float,
    policy_checkpoint: str,
    base_test_time: dict,
) -> dict:
    """Write report.json, report.md and learning_curve.png into ``root``; returns the report
    dict (``base_test_time``: the settings the base acted with, before and during training)."""
    from motif_rl.eval.protocol import pair_key
    from motif_rl.rl.callbacks import write_curve

    key = pair_key(cfg.robot, cfg.task)
    b, a = _pair_summary(before, key), _pair_summary(after, key)
    report = {
        "pair": key,
        "base_policy": cfg.policy,
        "base_test_time": base_test_time,
        "algo": cfg.algo,
        "env_steps": env_steps,
        "train_seconds": train_seconds,
        "policy_checkpoint": policy_checkpoint,
        "training_episodes": len(rows),
        "before": b,
        "after": a,
        "delta_success_once": None
        if (a is None or b is None)
        else a["success_once"] - b["success_once"],
        "config": to_dict(cfg),
    }
    write_curve(root / "curve.csv", rows)
    plot_learning_curve(
        root / "learning_curve.png",
        rows,
        b,
        a,
        f"{key}: residual {cfg.algo.upper()} on {Path(cfg.policy).name}"
        f"{settings_text(base_test_time)}",
    )
    atomic_write_json(root / "report.json", report)
    atomic_write_text(root / "report.md", report_markdown(report))
    return report
