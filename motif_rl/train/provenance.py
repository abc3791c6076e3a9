"""Where a run came from: git commit (read-only git calls) and package versions."""

from __future__ import annotations

import subprocess
from datetime import datetime, timezone
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def git_commit() -> dict:
    """``{"commit": sha or "unknown", "dirty": bool | None}`` of the source tree."""
    try:
        sha = subprocess.run(
            ["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(REPO_ROOT), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
        return {"commit": sha, "dirty": bool(status.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": None}


def versions() -> dict:
    import tensordict
    import torch
    import torchrl

    import motif_rl

    return {
        "motif_rl": motif_rl.__version__,
        "torch": torch.__version__,
        "tensordict": tensordict.__version__,
        "torchrl": torchrl.__version__,
    }


def utc_now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def run_manifest(
    stage: str, cfg, *, step: int, total_steps: int, num_train_windows: int, robots=None, **extra
) -> dict:
    """The ``manifest.json`` every stage writes: stage, recipe, dataset + split, git, seed, step,
    versions.

    ``extra`` holds the stage's own entries (e.g. its frozen inputs' fingerprints).
    """
    d = cfg.data
    dataset = {
        "source": d.source,
        "dataset_dir": d.dataset_dir,
        "shots": d.shots,
        "full_demos": d.full_demos,
        "allocation": d.allocation,
        "num_train_windows": int(num_train_windows),
    }
    if robots is not None:
        dataset["robots"] = robots
    return {
        "stage": stage,
        "recipe": cfg.name,
        **extra,
        "dataset": dataset,
        # what eval reads back (motif_rl.eval.protocol.allocation_from_manifest)
        "split": {
            "subset": "train",
            "allocation": d.allocation,
            "shots": d.shots,
            "full_demos": d.full_demos,
        },
        "git": git_commit(),
        "seed": cfg.seed,
        "step": step,
        "total_steps": total_steps,
        "created": utc_now(),
        "versions": versions(),
    }
