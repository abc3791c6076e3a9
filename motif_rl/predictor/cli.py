"""``motif-rl train predictor --recipe NAME --tokenizer CKPT [key=value ...]``.

Imports only argparse/stdlib at module level; the handler imports torch & co.
Wiring (in ``motif_rl/train/cli.py``): replace the placeholder "predictor" parser with
``add_train_predictor_parser(train)``.
"""

from __future__ import annotations

import sys

from motif_rl.distributed.launch import (
    add_nproc_option,
    command_words,
    is_main_process,
    relaunch,
    should_relaunch,
)


def cmd_train_predictor(args) -> int:
    if should_relaunch(args.nproc):  # --nproc N: the same command in N torchrun processes
        return relaunch(args.nproc, command_words(args, ["train", "predictor"], ("recipe", "tokenizer", "out"), ("resume", "no_progress")))
    from pathlib import Path

    from motif_rl.config import ConfigError
    from motif_rl.distributed import shutdown
    from motif_rl.predictor.recipe import load_predictor_recipe
    from motif_rl.predictor.train import FrozenModuleChangedError, train_predictor
    from motif_rl.train.checkpoint import CheckpointError
    from motif_rl.train.tokenizer import NonFiniteLossError

    try:
        cfg, pcfg = load_predictor_recipe(args.recipe, args.overrides)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("runs") / cfg.name / "predictor"
    tokenizer = args.tokenizer or pcfg.tokenizer_checkpoint or str(Path("runs") / cfg.name / "tokenizer")
    try:
        final = train_predictor(cfg, pcfg, out, tokenizer_checkpoint=tokenizer, resume=args.resume, progress=not args.no_progress)
    except (CheckpointError, FileExistsError, FileNotFoundError, NonFiniteLossError, FrozenModuleChangedError, KeyError, RuntimeError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        shutdown()  # leave the torchrun process group, if any
    if is_main_process():
        print(f"[train predictor] done: {final} (held-out metrics: {out / 'eval.json'})")
    return 0


def add_train_predictor_parser(train_subparsers) -> None:
    """Add ``predictor`` to the ``motif-rl train`` sub-commands."""
    p = train_subparsers.add_parser("predictor", help="Stage II: the multimodal motif predictor (perceiver over frozen encoders)")
    p.add_argument("--recipe", required=True, help="recipe name under recipes/ (e.g. cpu, paper) or a .yaml path")
    p.add_argument("--tokenizer", default=None, help="the frozen Stage I checkpoint or run dir (default: predictor.tokenizer_checkpoint, else runs/<recipe>/tokenizer)")
    p.add_argument("--out", default=None, help="run folder (default: runs/<recipe>/predictor)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its latest checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_nproc_option(p)
    p.add_argument("overrides", nargs="*", metavar="key=value", help="dotted config overrides, e.g. predictor.train.epochs=1 predictor.encoders.language=minilm")
    p.set_defaults(func=cmd_train_predictor)


def _main(argv=None) -> int:  # python -m motif_rl.predictor.cli predictor --recipe cpu ...
    import argparse

    parser = argparse.ArgumentParser(prog="motif-rl train")
    add_train_predictor_parser(parser.add_subparsers(dest="train_command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(_main())
