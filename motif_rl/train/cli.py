"""``motif-rl train tokenizer|predictor|policy`` and ``motif-rl analyze tokenizer``.

Imports only argparse at module level; the handlers import torch & co.
"""

from __future__ import annotations

import argparse
import sys

from motif_rl.distributed.launch import (
    add_nproc_option,
    command_words,
    is_main_process,
    relaunch,
    should_relaunch,
)


def cmd_train_tokenizer(args) -> int:
    if should_relaunch(args.nproc):  # --nproc N: the same command in N torchrun processes
        return relaunch(args.nproc, command_words(args, ["train", "tokenizer"], ("recipe", "out"), ("resume", "no_progress")))
    from pathlib import Path

    from motif_rl.config import ConfigError, load_recipe
    from motif_rl.distributed import shutdown
    from motif_rl.train.checkpoint import CheckpointError
    from motif_rl.train.tokenizer import NonFiniteLossError, train_tokenizer

    try:
        cfg = load_recipe(args.recipe, args.overrides)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("runs") / cfg.name / "tokenizer"
    try:
        final = train_tokenizer(cfg, out, resume=args.resume, progress=not args.no_progress)
    except (CheckpointError, FileExistsError, NonFiniteLossError, RuntimeError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        shutdown()  # leave the torchrun process group, if any
    if is_main_process():
        print(f"[train tokenizer] done: {final}")
    return 0


def cmd_analyze_tokenizer(args) -> int:
    from pathlib import Path

    from motif_rl.tokenizer.analysis import analyze_tokenizer, format_report
    from motif_rl.train.checkpoint import CheckpointError

    try:
        report = analyze_tokenizer(args.checkpoint, out_dir=Path(args.out) if args.out else None, num_windows=args.windows, seed=args.seed)
    except (CheckpointError, RuntimeError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(format_report(report))
    return 0


def register(subparsers) -> None:
    """Add the ``train`` and ``analyze`` command groups."""
    train = subparsers.add_parser("train", help="train one MOTIF stage").add_subparsers(dest="train_command", required=True)
    p = train.add_parser("tokenizer", help="Stage I: the action-motif tokenizer (VQ-VAE)")
    p.add_argument("--recipe", required=True, help="recipe name under recipes/ (e.g. cpu, paper) or a .yaml path")
    p.add_argument("--out", default=None, help="run folder (default: runs/<recipe>/tokenizer)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its latest checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_nproc_option(p)
    p.add_argument("overrides", nargs="*", metavar="key=value", help="dotted config overrides, e.g. tokenizer.train.epochs=2")
    p.set_defaults(func=cmd_train_tokenizer)
    # Stages II and III (and the DP baseline) register their own subcommands.
    from motif_rl.policy.cli import add_train_parsers
    from motif_rl.predictor.cli import add_train_predictor_parser

    add_train_predictor_parser(train)
    add_train_parsers(train)

    analyze = subparsers.add_parser("analyze", help="inspect trained models").add_subparsers(dest="analyze_command", required=True)
    p = analyze.add_parser("tokenizer", help="held-out reconstruction, codebook usage, embodiment probe, retrieval, 2-D plot")
    p.add_argument("checkpoint", help="a tokenizer checkpoint dir, or a run dir (its latest checkpoint)")
    p.add_argument("--out", default=None, help="where to write the report (default: <checkpoint>/analysis)")
    p.add_argument("--windows", type=int, default=2048, help="held-out windows to analyse")
    p.add_argument("--seed", type=int, default=0, help="seed of the held-out window draw and the probe")
    p.set_defaults(func=cmd_analyze_tokenizer)


def _main(argv=None) -> int:  # python -m motif_rl.train.cli ...
    parser = argparse.ArgumentParser(prog="motif-rl")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(_main())
