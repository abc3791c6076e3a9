"""``motif-rl train tokenizer|predictor|policy`` and ``motif-rl analyze tokenizer``.

Imports only argparse at module level; the handlers import torch & co.
"""

from __future__ import annotations

import argparse
import sys

from motif_rl.train.command import add_stage_arguments, run_stage_command


def cmd_train_tokenizer(args) -> int:
    from pathlib import Path

    def load():
        from motif_rl.config import load_recipe

        return load_recipe(args.recipe, args.overrides)

    def train(cfg):
        from motif_rl.train.tokenizer import train_tokenizer

        return train_tokenizer(
            cfg,
            Path(args.out) if args.out else Path("runs") / cfg.name / "tokenizer",
            resume=args.resume,
            progress=not args.no_progress,
        )

    return run_stage_command(args, "tokenizer", load, train)


def cmd_analyze_tokenizer(args) -> int:
    from pathlib import Path

    from motif_rl.tokenizer.analysis import analyze_tokenizer, format_report
    from motif_rl.train.checkpoint import CheckpointError

    try:
        report = analyze_tokenizer(
            args.checkpoint,
            out_dir=Path(args.out) if args.out else None,
            num_windows=args.windows,
            seed=args.seed,
        )
    except (CheckpointError, RuntimeError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(format_report(report))
    return 0


def register(subparsers) -> None:
    """Add the ``train`` and ``analyze`` command groups."""
    train = subparsers.add_parser("train", help="train one MOTIF stage").add_subparsers(
        dest="train_command", required=True
    )
    p = train.add_parser("tokenizer", help="Stage I: the action-motif tokenizer (VQ-VAE)")
    add_stage_arguments(p, "runs/<recipe>/tokenizer", "tokenizer.train.epochs=2")
    p.set_defaults(func=cmd_train_tokenizer)
    # Stages II and III (and the DP baseline) register their own subcommands.
    from motif_rl.policy.cli import add_train_parsers
    from motif_rl.predictor.cli import add_train_predictor_parser

    add_train_predictor_parser(train)
    add_train_parsers(train)

    analyze = subparsers.add_parser("analyze", help="inspect trained models").add_subparsers(
        dest="analyze_command", required=True
    )
    p = analyze.add_parser(
        "tokenizer",
        help="held-out reconstruction, codebook usage, embodiment probe, retrieval, 2-D plot",
    )
    p.add_argument(
        "checkpoint", help="a tokenizer checkpoint dir, or a run dir (its latest checkpoint)"
    )
    p.add_argument(
        "--out", default=None, help="where to write the report (default: <checkpoint>/analysis)"
    )
    p.add_argument("--windows", type=int, default=2048, help="held-out windows to analyse")
    p.add_argument(
        "--seed", type=int, default=0, help="seed of the held-out window draw and the probe"
    )
    p.set_defaults(func=cmd_analyze_tokenizer)


def _main(argv=None) -> int:  # python -m motif_rl.train.cli ...
    parser = argparse.ArgumentParser(prog="motif-rl")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(_main())
