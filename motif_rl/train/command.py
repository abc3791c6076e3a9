"""What every ``motif-rl train <stage>`` command shares: its options and its handler's shape.

    --recipe NAME [--out DIR] [--resume] [--no-progress] [--nproc N] [key=value ...]

    handler: (--nproc N: relaunch under torchrun) -> load the recipe (bad config: exit 2)
             -> train (bad input / checkpoint / NaN: exit 1) -> leave the process group
             -> rank 0 prints "[train <stage>] done: <final checkpoint>"

Imports only argparse-level modules; ``load`` and ``train`` import torch & co. lazily.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from motif_rl.distributed.launch import (
    add_nproc_option,
    command_words,
    is_main_process,
    relaunch,
    should_relaunch,
)


def add_stage_arguments(
    parser, out_default: str, overrides_example: str, extra: Callable | None = None
) -> None:
    """The options of a ``train <stage>`` parser; ``extra(parser)`` adds the stage's own (before
    the overrides)."""
    parser.add_argument(
        "--recipe",
        required=True,
        help="recipe name under recipes/ (e.g. cpu, paper) or a .yaml path",
    )
    if extra is not None:
        extra(parser)
    parser.add_argument("--out", default=None, help=f"run folder (default: {out_default})")
    parser.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its latest checkpoint"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_nproc_option(parser)
    parser.add_argument(
        "overrides",
        nargs="*",
        metavar="key=value",
        help=f"dotted config overrides, e.g. {overrides_example}",
    )


def run_stage_command(
    args,
    stage: str,
    load: Callable[[], object],
    train: Callable[[object], Path],
    *,
    extra_options: tuple[str, ...] = (),
    done_note: Callable[[Path], str] | None = None,
) -> int:
    """Run one ``motif-rl train <stage>`` invocation; returns the exit code.

    load(): the parsed recipe (raises ``ConfigError`` / ``ValueError`` on a bad one).
    train(loaded): trains and returns the final checkpoint.
    extra_options: the stage's own ``--name VALUE`` options (for the torchrun relaunch).
    done_note(final): appended to the "done" line.
    """
    if should_relaunch(args.nproc):  # --nproc N: the same command in N torchrun processes
        return relaunch(
            args.nproc,
            command_words(
                args, ["train", stage], ("recipe", *extra_options, "out"), ("resume", "no_progress")
            ),
        )
    from motif_rl.config import ConfigError
    from motif_rl.distributed import shutdown

    try:
        loaded = load()
    except (ConfigError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    try:
        final = train(loaded)
    except (
        OSError,
        KeyError,
        RuntimeError,
        ValueError,
    ) as err:  # CheckpointError, NonFiniteLossError, ... are RuntimeErrors
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        shutdown()  # leave the torchrun process group, if any
    if is_main_process():
        print(f"[train {stage}] done: {final}{done_note(Path(final)) if done_note else ''}")
    return 0
