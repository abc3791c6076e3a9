"""``motif-rl run --recipe NAME [key=value ...]`` and
``motif-rl sweep --recipes A,B --shots 1,5 [key=value ...]``."""

from __future__ import annotations

import sys

RUN_ERRORS = (RuntimeError, ValueError, KeyError, FileExistsError)


def cmd_run(args) -> int:
    from motif_rl.config import ConfigError
    from motif_rl.config.loader import load_run_recipe
    from motif_rl.io import output_folder
    from motif_rl.recipes.pipeline import RecipeRun, run_dir_for

    try:
        output_folder(args.runs_dir, "--runs-dir")  # an existing file: a clear error, exit 2
        cfg, dp = load_run_recipe(args.recipe, args.overrides)
        run_dir = run_dir_for(cfg, args.runs_dir, dp)
        run = RecipeRun(cfg, run_dir, progress=not args.no_progress, dp=dp)
    except (ConfigError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(
        f"[run] recipe {cfg.name!r} ({cfg.run.method}) -> {run_dir} (rerun the same command to "
        f"resume); shared stages in {run.stages_root}"
    )
    try:
        results = run.run()
    except RUN_ERRORS as err:
        print(f"error: {err}", file=sys.stderr)
        print(
            f"[run] outputs so far are in {run_dir}; fix the problem and rerun to resume",
            file=sys.stderr,
        )
        return 1
    from motif_rl.recipes.summary import print_run_summary

    if results is not None:
        from motif_rl.eval.tables import run_report_markdown

        print(run_report_markdown(results))
    print_run_summary(run_dir, results=results)  # the last thing a run prints: what, where, how
    return 0


def cmd_sweep(args) -> int:
    from motif_rl.io import OutputPathError, output_folder
    from motif_rl.recipes.sweep import (
        SweepError,
        parse_recipes,
        parse_shots,
        plan_sweep,
        run_sweep,
        sweep_dir_for,
    )

    try:
        output_folder(args.runs_dir, "--runs-dir")
        cells = plan_sweep(
            parse_recipes(args.recipes), parse_shots(args.shots), args.overrides, args.runs_dir
        )
    except (SweepError, OutputPathError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = sweep_dir_for(cells, args.runs_dir)
    print(
        f"[sweep] {len(cells)} cells ({', '.join(c.name for c in cells)}) -> {out} (rerun the same "
        "command to resume)"
    )
    try:
        record = run_sweep(cells, out, progress=not args.no_progress, plots=not args.no_plots)
    except RUN_ERRORS as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print((out / "comparison.md").read_text())
    failed = [c for c in record["cells"] if c["status"] != "done"]
    print(
        f"[sweep] report: {out} ({len(record['cells']) - len(failed)}/{len(record['cells'])} cells "
        "finished)"
    )
    for c in failed:
        print(
            f"error: {c['recipe']} K={c['shots']}: {c.get('error', c['status'])}", file=sys.stderr
        )
    return 1 if failed else 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run",
        help="run a whole recipe: demos -> Stage I -> II -> III (or the DP baseline) -> evaluation "
        "-> report",
    )
    p.add_argument(
        "--recipe",
        required=True,
        help="recipe name under recipes/ (e.g. quickstart, sim-interleaved-cpu, no-motif) or a "
        ".yaml path",
    )
    p.add_argument(
        "--runs-dir",
        default="runs",
        help="root of the run directories and of the shared stages in <runs>/_stages "
        "(default: ./runs)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument(
        "overrides",
        nargs="*",
        metavar="key=value",
        help="dotted config overrides, e.g. data.shots=1 run.eval_episodes=5 (baseline_dp.* for "
        "the DP baseline)",
    )
    p.set_defaults(func=cmd_run)
    s = subparsers.add_parser(
        "sweep",
        help="run recipes x shot counts, then one comparison report (table + success-vs-K plot)",
    )
    s.add_argument(
        "--recipes",
        required=True,
        help="comma-separated recipe names, e.g. sim-interleaved-cpu,no-motif,diffusion-policy",
    )
    s.add_argument(
        "--shots",
        default="1,3,5,10,50",
        help="comma-separated shot counts K (default: 1,3,5,10,50)",
    )
    s.add_argument(
        "--runs-dir",
        default="runs",
        help="root of the run directories; the report goes to <runs>/sweep/<hash> "
        "(default: ./runs)",
    )
    s.add_argument("--no-progress", action="store_true", help="no progress bars")
    s.add_argument("--no-plots", action="store_true", help="tables only (no matplotlib)")
    s.add_argument(
        "overrides",
        nargs="*",
        metavar="key=value",
        help="dotted overrides applied to every cell, e.g. run.eval_episodes=10",
    )
    s.set_defaults(func=cmd_sweep)
