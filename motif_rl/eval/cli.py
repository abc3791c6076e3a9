"""``motif-rl eval`` (not yet available) and ``motif-rl report RUN_DIR [RUN_DIR ...]``.

Imports only argparse and the stdlib at module level; handlers import the rest.
"""

from __future__ import annotations

import sys


def cmd_eval(args) -> int:
    print(
        "motif-rl eval: not yet available: needs a trained policy (issue 7). "
        "`motif-rl report RUN_DIR ...` works on existing results.json files.",
        file=sys.stderr,
    )
    return 2


def cmd_report(args) -> int:
    from motif_rl.eval.report import merge_runs
    from motif_rl.eval.results import ResultsError

    try:
        written = merge_runs(args.run_dirs, args.out, plots=not args.no_plots)
    except (ResultsError, ValueError, KeyError) as err:
        print(f"error: {err.args[0] if isinstance(err, KeyError) else err}", file=sys.stderr)
        return 1
    for path in written:
        print(f"[report] wrote {path}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("eval", help="evaluate a policy on (robot, task) pairs (needs issue 7)")
    p.set_defaults(func=cmd_eval, accepts_any=True)

    p = subparsers.add_parser(
        "report",
        help="merge evaluation runs into one comparison table and plot",
        description="Merge several evaluation runs (methods x shot counts) into comparison.md/.csv/.json "
        "and PNG plots. Each RUN_DIR holds a results.json (or eval/results.json).",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="evaluation output dirs (or results.json files)")
    p.add_argument("--out", default="report", help="folder for the comparison files (default: ./report)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=cmd_report)
