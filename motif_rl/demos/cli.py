"""``motif-rl demos generate|inspect|render``. Only argparse at module level."""

from __future__ import annotations

import sys


def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def cmd_generate(args) -> int:
    from motif_rl.demos.generate import GenerateConfig, generate
    from motif_rl.demos.record import PairGenerationError
    from motif_rl.embodiment import list_embodiments
    from motif_rl.envs.spec import list_tasks
    from motif_rl.io import OutputPathError

    try:
        cfg = GenerateConfig(
            out=args.out,
            robots=list_embodiments() if args.robots == "all" else _csv(args.robots),
            tasks=list_tasks() if args.tasks == "all" else _csv(args.tasks),
            num=args.num,
            seed=args.seed,
            workers=args.workers,
            max_attempts=args.max_attempts,
            hold_steps=args.hold_steps,
        )
    except (KeyError, ValueError) as err:
        print(f"error: {err.args[0] if isinstance(err, KeyError) else err}", file=sys.stderr)
        return 2
    try:
        errors = generate(cfg)
    except (OutputPathError, PairGenerationError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2 if isinstance(err, OutputPathError) else 1
    for err in errors.values():
        print(f"error: {err}", file=sys.stderr)
    total = len(cfg.robots) * len(cfg.tasks)
    print(f"[demos] {total - len(errors)}/{total} pairs complete in {cfg.out}")
    return 1 if errors else 0


def cmd_inspect(args) -> int:
    from motif_rl.data.trajectory_file import DataFormatError
    from motif_rl.demos.inspect import format_table, inspect_dataset

    try:
        summaries, problems = inspect_dataset(args.dir)
    except DataFormatError as err:  # an unreadable manifest
        summaries, problems = [], [str(err)]
    if summaries:
        print(format_table(summaries))
    for p in problems:
        print(f"error: {p}", file=sys.stderr)
    print(f"[demos] {len(summaries)} pairs readable, {len(problems)} problems")
    return 1 if problems else 0


def cmd_render(args) -> int:
    from motif_rl.demos.render import RenderError, render_dataset
    from motif_rl.io import OutputPathError

    try:
        render_dataset(
            args.dir,
            args.out,
            robots=None if args.robots == "all" else _csv(args.robots),
            tasks=None if args.tasks == "all" else _csv(args.tasks),
            max_episodes=args.max_episodes,
            workers=args.workers,
        )
    # ValueError: a DataFormatError of the source, or --workers < 1
    except (OutputPathError, FileExistsError, KeyError, ValueError, RenderError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


def register(subparsers) -> None:
    demos = subparsers.add_parser("demos", help="expert demonstrations: generate, inspect, render")
    sub = demos.add_subparsers(dest="demos_command", required=True)

    g = sub.add_parser(
        "generate", help="record motion-planning expert demos for (robot, task) pairs"
    )
    g.add_argument("--robots", default="all", help="comma-separated robots, or 'all'")
    g.add_argument("--tasks", default="all", help="comma-separated tasks, or 'all'")
    g.add_argument("--num", type=int, default=50, help="successful demos per pair")
    g.add_argument("--out", required=True, help="dataset directory (an existing one is extended)")
    g.add_argument(
        "--workers", type=int, default=1, help="worker processes (one pair each at a time)"
    )
    g.add_argument(
        "--seed",
        type=int,
        default=0,
        help="base seed: attempt i uses seed + i (must stay < 1000000)",
    )
    g.add_argument(
        "--max-attempts",
        type=int,
        default=None,
        help="attempts per pair before giving up (default 3*num+10)",
    )
    g.add_argument(
        "--hold-steps",
        type=int,
        default=0,
        metavar="N",
        help="record N more steps after the first success, holding the expert's last targets "
        "(default 0: end at the success)",
    )
    g.set_defaults(func=cmd_generate)

    i = sub.add_parser(
        "inspect", help="per-pair statistics; non-zero exit on a corrupt or partial dataset"
    )
    i.add_argument("dir", help="dataset directory")
    i.set_defaults(func=cmd_inspect)

    r = sub.add_parser(
        "render", help="replay env states to add RGB camera observations (new dataset dir)"
    )
    r.add_argument("dir", help="state-only dataset directory")
    r.add_argument("--out", required=True, help="new dataset directory with RGB observations")
    r.add_argument("--robots", default="all")
    r.add_argument("--tasks", default="all")
    r.add_argument(
        "--max-episodes", type=int, default=None, help="render only the first N episodes per pair"
    )
    r.add_argument(
        "--workers", type=int, default=1, help="worker processes (one pair each at a time)"
    )
    r.set_defaults(func=cmd_render)
