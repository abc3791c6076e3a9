"""``motif-rl sweep``: a grid of recipes x shot counts, then one comparison report.

    cells   = [(recipe, K) for recipe in --recipes for K in --shots]
    cell    = motif-rl run --recipe <recipe> data.shots=K [key=value ...]    (its own run dir)
    report  = motif-rl report <every finished cell>  ->  <runs>/sweep/<hash>/
              comparison.md / .csv / .json, success_vs_k.png, pairs_K<k>.png

Every cell is loaded (and checked) before anything runs, so a typo fails at once. The sweep
folder is named by the hash of its cells' run folders, so the same command resumes: finished
cells return at once (their run dirs and shared stages are reused), interrupted ones continue.
A failing cell is recorded in ``sweep.json`` and the others go on; the report covers the
finished ones and the command exits 1.
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from motif_rl.config.overrides import ConfigError
from motif_rl.io import atomic_write_text
from motif_rl.recipes.stages import digest


class SweepError(ValueError):
    """A sweep argument that cannot work (the message names it and the fix)."""


def parse_recipes(text: str) -> list[str]:
    """``"A,B"`` -> ``["A", "B"]``, each a recipe ``motif-rl run`` knows (else the known ones are
    listed)."""
    from motif_rl.config.loader import list_recipes

    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise SweepError(
            "--recipes is empty: give comma-separated recipe names, e.g. --recipes "
            "sim-interleaved-cpu,no-motif"
        )
    known = list_recipes()
    unknown = [
        n
        for n in names
        if n not in known and not (n.endswith((".yaml", ".yml")) and Path(n).is_file())
    ]
    if unknown:
        raise SweepError(
            f"unknown recipe(s) {', '.join(unknown)}; known recipes: {', '.join(known)}"
        )
    if len(set(names)) != len(names):
        raise SweepError(f"--recipes lists a recipe twice: {text}")
    return names


def parse_shots(text: str) -> list[int]:
    """``"1,3,5"`` -> ``[1, 3, 5]``: distinct integers >= 1."""
    words = [w.strip() for w in text.split(",") if w.strip()]
    if not words:
        raise SweepError(
            "--shots is empty: give comma-separated shot counts K, e.g. --shots 1,3,5,10,50"
        )
    shots = []
    for w in words:
        try:
            k = int(w)
        except ValueError:
            raise SweepError(
                f"--shots: {w!r} is not an integer shot count (K demos per Few pair), e.g. --shots "
                "1,3,5,10,50"
            ) from None
        if k < 1:
            raise SweepError(f"--shots: K={k} must be >= 1 (K demos per Few pair)")
        shots.append(k)
    if len(set(shots)) != len(shots):
        raise SweepError(f"--shots lists a shot count twice: {text}")
    return shots


@dataclass
class SweepCell:
    """One (recipe, K) run of the grid."""

    recipe: str
    shots: int
    cfg: object  # RecipeConfig
    dp: object  # DiffusionPolicyConfig | None
    run_dir: Path

    @property
    def name(self) -> str:
        return f"{self.recipe} K={self.shots}"


def plan_sweep(
    recipes: list[str], shots: list[int], overrides: list[str], runs_root: str | Path = "runs"
) -> list[SweepCell]:
    """Load and check every cell (``overrides`` + ``data.shots=K``) before anything runs."""
    from motif_rl.config.loader import load_run_recipe
    from motif_rl.recipes.pipeline import check_demo_budget, run_dir_for

    if any(w.split("=", 1)[0].strip() == "data.shots" for w in overrides):
        raise SweepError("data.shots is set by --shots in a sweep: drop the data.shots= override")
    cells = []
    for recipe in recipes:
        for k in shots:
            try:
                cfg, dp = load_run_recipe(recipe, [*overrides, f"data.shots={k}"])
                check_demo_budget(cfg)
                if not cfg.run.eval:
                    raise ValueError("run.eval=false, but a sweep compares evaluations")
            except (ConfigError, ValueError) as err:
                raise SweepError(f"{recipe} K={k}: {err}") from None
            cells.append(SweepCell(recipe, k, cfg, dp, run_dir_for(cfg, runs_root, dp)))
    return cells


def sweep_dir_for(cells: list[SweepCell], runs_root: str | Path = "runs") -> Path:
    """``<runs>/sweep/<hash of the cells' run folders>``."""
    return Path(runs_root) / "sweep" / digest([str(c.run_dir) for c in cells])


def run_sweep(
    cells: list[SweepCell], out_dir: str | Path, progress: bool = True, plots: bool = True
) -> dict:
    """Run every cell (in order, resuming), then write the comparison report into ``out_dir``.

    Returns the sweep record (``sweep.json``): cells with status ``done`` / ``failed`` and the
    report files.
    """
    from motif_rl.eval.report import merge_runs
    from motif_rl.recipes.pipeline import RecipeRun

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    record = {
        "command": shlex.join(["motif-rl", *sys.argv[1:]]),
        "cells": [
            {"recipe": c.recipe, "shots": c.shots, "run_dir": str(c.run_dir), "status": "pending"}
            for c in cells
        ],
    }
    path = out_dir / "sweep.json"

    def save() -> None:
        atomic_write_text(path, json.dumps(record, indent=2, sort_keys=True))

    save()
    for i, (cell, entry) in enumerate(zip(cells, record["cells"])):
        print(f"[sweep] == cell {i + 1}/{len(cells)}: {cell.name} -> {cell.run_dir} ==", flush=True)
        t0 = time.perf_counter()
        try:
            RecipeRun(cell.cfg, cell.run_dir, progress=progress, dp=cell.dp).run()
            entry.update(status="done", seconds=round(time.perf_counter() - t0, 1))
        except (RuntimeError, ValueError, KeyError, FileExistsError) as err:
            entry.update(
                status="failed",
                error=f"{type(err).__name__}: {err}",
                seconds=round(time.perf_counter() - t0, 1),
            )
            print(
                f"[sweep] {cell.name} failed: {err} (the other cells go on; rerun the sweep to "
                "retry it)",
                file=sys.stderr,
                flush=True,
            )
        save()
    done = [Path(e["run_dir"]) for e in record["cells"] if e["status"] == "done"]
    if not done:
        raise RuntimeError(f"no cell of the sweep finished; see {path}")
    record["report"] = [str(p) for p in merge_runs(done, out_dir, plots=plots)]
    save()
    return record
