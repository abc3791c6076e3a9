"""Silence the third-party messages that every env creation or dataset load printed and that say
nothing to a user of motif-rl (each eval worker and demo process repeated them).

The filtered list (docs/output.md keeps the same list):

    mani_skill  'No initial pose set for actor builder of goal_region ...'   (ManiSkill's own
                tasks build their goal markers without a pose; harmless, a note for task authors)
    mani_skill  'mani_skill is not installed with git.'  (it looks for its own git commit to
                record in trajectory metadata; a pip install has none)
    gymnasium   "Box low's/high's precision lowered by casting to float32"   (ManiSkill's float64
                action bounds; the cast is what every policy wants)
    torchrl     'Initialized LazyMemmapStorage with torch.Size([75482]) shape'  (INFO, once per
                loaded split and stage)

The render-device fallback warning ('Requested to use render device "sapien_cuda", but CUDA
device was not found') is avoided at its source: ``make_maniskill_env`` asks for the CPU
renderer when there is no CUDA. Everything else ManiSkill logs still shows.

``motif-rl --verbose`` (or ``MOTIF_VERBOSE=1`` in the environment, which worker processes
inherit) turns the filters off: :func:`quiet_third_party` then installs nothing.
"""

from __future__ import annotations

import logging
import os
import warnings

VERBOSE_ENV = "MOTIF_VERBOSE"  # "1": show the messages below (motif-rl --verbose sets it)

_DROPPED = (
    "No initial pose set for actor builder",
    "mani_skill is not installed with git",
    "Initialized LazyMemmapStorage",
)
_installed = False


class _DropKnownNoise(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        msg = record.getMessage()
        return not any(text in msg for text in _DROPPED)


def verbose() -> bool:
    """True when ``$MOTIF_VERBOSE`` asks for every third-party message (anything but "" / "0")."""
    return os.environ.get(VERBOSE_ENV, "").strip() not in ("", "0")


def quiet_third_party() -> None:
    """Install the filters once per process (idempotent; nothing under ``MOTIF_VERBOSE=1``)."""
    global _installed
    if _installed or verbose():
        return
    # ManiSkill's logger is named "mani_skill " (trailing space) and does not propagate.
    for name in ("mani_skill ", "mani_skill", "torchrl"):
        logging.getLogger(name).addFilter(_DropKnownNoise())
    warnings.filterwarnings(
        "ignore", message=r".*precision lowered by casting to float32.*", category=UserWarning
    )
    _installed = True
