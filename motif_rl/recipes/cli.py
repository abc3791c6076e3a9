"""``motif-rl run --recipe NAME [key=value ...]`` (and ``sweep``, not yet available)."""

from __future__ import annotations

import sys


def cmd_run(args) -> int:
    from motif_rl.config import ConfigError, load_recipe
    from motif_rl.recipes.pipeline import RecipeRun, run_dir_for

    try:
        cfg = load_recipe(args.recipe, args.overrides)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    run_dir = run_dir_for(cfg, args.runs_dir)
    print(f"[run] recipe {cfg.name!r} -> {run_dir} (rerun the same command to resume)")
    try:
        results = RecipeRun(cfg, run_dir, progress=not args.no_progress).run()
    except (RuntimeError, ValueError, KeyError, FileExistsError) as err:
        print(f"error: {err}", file=sys.stderr)
        print(f"[run] outputs so far are in {run_dir}; fix the problem and rerun to resume", file=sys.stderr)
        return 1
    if results is not None:
        from motif_rl.eval.tables import run_report_markdown

        print(run_report_markdown(results))
        print(f"[run] results, tables and plots: {run_dir / 'eval'}" + (f"; videos: {run_dir / 'eval' / 'videos'}" if cfg.run.eval_video else ""))
    return 0


def cmd_sweep(args) -> int:
    print("motif-rl sweep: not yet available (run each recipe with `motif-rl run`, then `motif-rl report`)", file=sys.stderr)
    return 2


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run a whole recipe: demos -> Stage I -> II -> III -> evaluation -> report")
    p.add_argument("--recipe", required=True, help="recipe name under recipes/ (e.g. quickstart) or a .yaml path")
    p.add_argument("--runs-dir", default="runs", help="root of the run directories (default: ./runs)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="dotted config overrides, e.g. run.eval_episodes=5")
    p.set_defaults(func=cmd_run)
    p = subparsers.add_parser("sweep", help="(not yet available) a grid of recipes x shot counts")
    p.set_defaults(func=cmd_sweep, accepts_any=True)
