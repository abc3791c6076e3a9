"""``--resume`` for every stage's loop: the latest checkpoint, checked, and its training state."""

from __future__ import annotations

from pathlib import Path

from motif_rl.checkpoint import (
    Checkpoint,
    CheckpointError,
    CheckpointManager,
    config_differences,
    load_checkpoint,
)
from motif_rl.config.neutral import with_neutral
from motif_rl.rng import restore_rng


def load_resume_checkpoint(
    ckpts: CheckpointManager, config: dict, resumable: tuple[str, ...]
) -> tuple[Path, Checkpoint]:
    """(path, checkpoint with train state) of the latest checkpoint; refuses one made with another
    config (dotted keys starting with one of ``resumable`` may differ)."""
    latest = ckpts.latest()
    if latest is None:
        raise CheckpointError(f"--resume: no checkpoint under {ckpts.root} to resume from")
    ckpt = load_checkpoint(latest, with_train_state=True)
    saved = with_neutral(ckpt.config)  # a setting added since: the value it trained with
    diffs = [d for d in config_differences(saved, config) if not d.startswith(resumable)]
    if diffs:
        raise CheckpointError(
            f"--resume: {latest} was trained with another config:\n  "
            + "\n  ".join(diffs)
            + "\nresume with the same recipe and overrides"
        )
    return latest, ckpt


def restore_train_state(ckpt: Checkpoint, optimizer, scheduler, generator) -> int:
    """Load optimiser, scheduler and RNG states from ``ckpt``; returns the step to continue from."""
    optimizer.load_state_dict(ckpt.train_state["optimizer"])
    scheduler.load_state_dict(ckpt.train_state["scheduler"])
    restore_rng(ckpt.train_state["rng"], generator)
    return int(ckpt.train_state["step"])
