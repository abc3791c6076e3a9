"""``motif-rl train predictor --recipe NAME --tokenizer CKPT [key=value ...]``.

Imports only argparse/stdlib at module level; the handler imports torch & co.
Registered by ``motif_rl/train/cli.py``'s ``register`` (``add_train_predictor_parser(train)``).
"""

from __future__ import annotations

import sys

from motif_rl.train.command import add_stage_arguments, run_stage_command


def cmd_train_predictor(args) -> int:
    from pathlib import Path

    def load():
        from motif_rl.predictor.recipe import load_predictor_recipe

        return load_predictor_recipe(args.recipe, args.overrides)

    def train(loaded):
        from motif_rl.predictor.train import train_predictor

        cfg, pcfg = loaded
        tokenizer = (
            args.tokenizer
            or pcfg.tokenizer_checkpoint
            or str(Path("runs") / cfg.name / "tokenizer")
        )
        out = Path(args.out) if args.out else Path("runs") / cfg.name / "predictor"
        return train_predictor(
            cfg,
            pcfg,
            out,
            tokenizer_checkpoint=tokenizer,
            resume=args.resume,
            progress=not args.no_progress,
        )

    return run_stage_command(
        args,
        "predictor",
        load,
        train,
        extra_options=("tokenizer",),
        done_note=lambda final: f" (held-out metrics: {final.parent.parent / 'eval.json'})",
    )


def add_train_predictor_parser(train_subparsers) -> None:
    """Add ``predictor`` to the ``motif-rl train`` sub-commands."""
    p = train_subparsers.add_parser(
        "predictor",
        help="Stage II: the multimodal motif predictor (perceiver over frozen encoders)",
    )
    tokenizer = lambda q: q.add_argument(  # noqa: E731
        "--tokenizer",
        default=None,
        help="the frozen Stage I checkpoint or run dir (default: predictor.tokenizer_checkpoint, else runs/<recipe>/tokenizer)",
    )
    add_stage_arguments(
        p,
        "runs/<recipe>/predictor",
        "predictor.train.epochs=1 predictor.encoders.language=minilm",
        extra=tokenizer,
    )
    p.set_defaults(func=cmd_train_predictor)


def _main(argv=None) -> int:  # python -m motif_rl.predictor.cli predictor --recipe cpu ...
    import argparse

    parser = argparse.ArgumentParser(prog="motif-rl train")
    add_train_predictor_parser(parser.add_subparsers(dest="train_command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(_main())
