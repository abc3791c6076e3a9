"""Where motif-rl keeps its files: the ManiSkill asset dir and its own cache.

ManiSkill reads ``MS_ASSET_DIR`` once, when ``mani_skill`` is first imported, so
:func:`configure_maniskill_asset_dir` must run before that import; ``motif_rl``'s
``__init__`` calls it.
"""

from __future__ import annotations

import os
from pathlib import Path


def motif_home() -> Path:
    """Root of motif-rl's own cache (``$MOTIF_HOME``, default ``~/.cache/motif-rl``)."""
    return Path(os.environ.get("MOTIF_HOME", Path.home() / ".cache" / "motif-rl")).expanduser()


def maniskill_asset_dir() -> Path:
    """The writable ManiSkill asset dir (``$MS_ASSET_DIR``, default ``$MOTIF_HOME/maniskill``).

    ManiSkill itself looks under ``<this>/data``.
    """
    return Path(os.environ.get("MS_ASSET_DIR", motif_home() / "maniskill")).expanduser()


def configure_maniskill_asset_dir() -> Path:
    """Point ManiSkill at the project's asset dir unless the user chose one."""
    path = maniskill_asset_dir()
    os.environ.setdefault("MS_ASSET_DIR", str(path))
    return path
