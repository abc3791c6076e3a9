"""``--nproc N``: rerun the same ``motif-rl`` command under ``torch.distributed.run`` (torchrun).

    motif-rl train tokenizer --recipe cpu --nproc 2 tokenizer.train.epochs=1
        == torchrun --standalone --nproc-per-node 2 -m motif_rl.cli train tokenizer --recipe cpu \\
           tokenizer.train.epochs=1

One node only (``--standalone``: torchrun picks a free local port); for several nodes call
torchrun yourself (docs/scaling.md). Stdlib only: the CLI modules import this at parse time.
"""

from __future__ import annotations

import os
import subprocess
import sys


def add_nproc_option(parser) -> None:
    """``--nproc N`` on a training command's parser."""
    parser.add_argument(
        "--nproc",
        type=int,
        default=1,
        metavar="N",
        help="train with N processes on this machine (torchrun, DistributedDataParallel; gloo on "
        "CPU, NCCL on GPUs); batch_size is per process, so the effective batch is N x batch_size",
    )


def command_words(
    args, command: list[str], options: tuple[str, ...] = (), flags: tuple[str, ...] = ()
) -> list[str]:
    """The words of ``motif-rl <command> ...`` that reproduce parsed ``args`` (without ``--nproc``).

    options: attribute names of ``--name VALUE`` options (None = not given).
    flags: attribute names of ``--name`` switches.
    """
    words = list(command)
    for name in options:
        value = getattr(args, name)
        if value is not None:
            words += [f"--{name.replace('_', '-')}", str(value)]
    words += [f"--{name.replace('_', '-')}" for name in flags if getattr(args, name)]
    return words + list(getattr(args, "overrides", []))


def relaunch(nproc: int, words: list[str]) -> int:
    """Run ``motif-rl <words>`` in ``nproc`` processes under torchrun; returns its exit code."""
    if nproc < 1:
        print(f"error: --nproc must be >= 1, got {nproc}", file=sys.stderr)
        return 2
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        f"--nproc-per-node={nproc}",
        "-m",
        "motif_rl.cli",
        *words,
    ]
    print("[distributed] " + " ".join(cmd[1:]), flush=True)
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")  # torchrun's default too; said here so it does not warn
    return subprocess.run(cmd, env=env).returncode


def should_relaunch(nproc: int) -> bool:
    """``--nproc`` other than 1 given in a process that torchrun did not start."""
    return nproc != 1 and int(os.environ.get("WORLD_SIZE", "1")) <= 1


def is_main_process() -> bool:
    """Rank 0 (or no torchrun at all): the process that prints the command's summary."""
    return os.environ.get("RANK", "0") == "0"
