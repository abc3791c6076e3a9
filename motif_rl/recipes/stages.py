"""Content-addressed stage outputs shared between recipe runs.

Each training stage writes into ``<runs>/_stages/<stage>/<hash>/``, where the hash covers the
config the stage trains with and the hash of the stage it builds on::

    tokenizer   = H(seed, device, data, tokenizer)
    predictor   = H(tokenizer hash, seed, device, data, tokenizer, predictor)
    policy      = H(predictor hash, seed, device, data, tokenizer, predictor, policy)
    baseline_dp = H(seed, device, data, tokenizer, baseline_dp)            (nothing upstream)
    render      = H(source dataset, pairs)                                  (RGB copy of the demos)

The config a stage trains with is the recipe's, *normalised* (:func:`stage_config`): the recipe
name and the sections the stage does not read (later stages, ``run``) are replaced by fixed
values, and ``data.dataset_dir`` is made absolute. So two recipes that differ only downstream
(``no-motif`` vs MOTIF: ``policy.motif``) get the same Stage I/II hash and the second run reuses
the first's checkpoints, while ``no-adv`` (``tokenizer.loss.use_adv``) changes every hash. The
stage's own resume check (its checkpoint's config.json against the config it is given) holds
because every run sharing a hash passes the same normalised config.

Test-time settings (:data:`TEST_TIME_KEYS`: ``policy.actor.*``, ``policy.flow.inference_steps``
/ ``integrator``, the DP's sampler keys) are left out of every hash: they change how a
checkpoint acts, not its weights. Two recipes that differ only there share their stages, and
each run's evaluation applies its own values (``EvalRequest.test_time``, recorded in
``results.json``). The stage's checkpoint keeps the values of the run that trained it. Settings
added later at the value that reproduces the stages before them
(``motif_rl.config.neutral.NEUTRAL_DEFAULTS``, e.g. ``policy.ema=false``) are left out too, so
adding a setting does not orphan the stages already trained.

A stage folder holds the training loop's files (``checkpoints/``, ``metrics.csv``, ``tb/``) plus
``stage.json`` (stage, hash, upstream, config, and - once finished - the final checkpoint and
validation metrics). A finished stage is reused without loading its data; an unfinished one is
resumed from its last checkpoint. A lock file serialises two runs that reach the same stage at
the same time (the second waits, then finds it finished).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from motif_rl.config import (
    DataConfig,
    PolicyStageConfig,
    PredictorStageConfig,
    RecipeConfig,
    RunConfig,
)
from motif_rl.config.neutral import without_neutral
from motif_rl.config.overrides import dotted_parent, to_dict
from motif_rl.io import atomic_symlink, atomic_write_text, folder_lock

STAGES_DIRNAME = "_stages"
STAGE_FILE = "stage.json"
SHARED_NAME = (
    "shared-stage"  # the recipe name every stage trains under (names never change weights)
)
# Sections a stage reads (beyond seed, device, data); the others are reset to their defaults.
STAGE_SECTIONS = {
    "tokenizer": ("tokenizer",),
    "predictor": ("tokenizer", "predictor"),
    "policy": ("tokenizer", "predictor", "policy"),
    "baseline_dp": (
        "tokenizer",
    ),  # tokenizer kept only because RecipeConfig checks it against data.window_size
}


def _test_time_keys() -> tuple[str, ...]:
    from motif_rl.baselines.rollout_settings import ROLLOUT_KEYS as DP_KEYS
    from motif_rl.policy.rollout_settings import ROLLOUT_KEYS as POLICY_KEYS

    return (*POLICY_KEYS, *DP_KEYS)


# dotted keys no stage's weights depend on (motif_rl.{policy,baselines}.rollout_settings)
TEST_TIME_KEYS = _test_time_keys()


def without_test_time(config: dict) -> dict:
    """A copy of a stage's JSON ``config`` without the :data:`TEST_TIME_KEYS` and the settings at
    their neutral value (``motif_rl.config.neutral``): what it hashes."""
    out = without_neutral(json.loads(json.dumps(config, default=str)))
    for dotted in TEST_TIME_KEYS:
        node, name = dotted_parent(out, dotted)
        if node is not None:
            node.pop(name, None)
    return out


def digest(obj) -> str:
    """First 12 hex digits of the sha256 of ``obj``'s canonical JSON."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:12]


def normalized_data(data: DataConfig, dataset_dir: str | Path | None = None) -> DataConfig:
    """``data`` with an absolute ``dataset_dir`` (``dataset_dir`` replaces it, e.g. the RGB copy);
    for synthetic data, whose folder comes from the synthetic_* fields, the default folder name."""
    if data.source == "synthetic":
        return dataclasses.replace(data, dataset_dir=DataConfig().dataset_dir)
    return dataclasses.replace(
        data, dataset_dir=str(Path(dataset_dir or data.dataset_dir).resolve())
    )


def stage_config(cfg: RecipeConfig, stage: str, data: DataConfig | None = None) -> RecipeConfig:
    """The config stage ``stage`` trains with: ``cfg`` with the name, the ``run`` section and the
    sections the stage does not read set to fixed values, and ``data`` (default: ``cfg.data``)
    normalised."""
    keep = STAGE_SECTIONS[stage]
    fresh = {"predictor": PredictorStageConfig(), "policy": PolicyStageConfig()}
    return dataclasses.replace(
        cfg,
        name=SHARED_NAME,
        data=normalized_data(data or cfg.data),
        run=RunConfig(),
        **{section: value for section, value in fresh.items() if section not in keep},
    )


@dataclass(frozen=True)
class StageSpec:
    """One content-addressed stage: what it trains with and what it builds on."""

    stage: str  # "tokenizer", "predictor", "policy", "baseline_dp" or "render"
    config: dict  # JSON-able config the stage's output depends on
    upstream: str | None = None  # hash of the stage it builds on (None: nothing)

    @property
    def hash(self) -> str:
        return digest({"stage": self.stage, "config": self.config, "upstream": self.upstream})

    def folder(self, stages_root: str | Path) -> Path:
        return Path(stages_root) / self.stage / self.hash


def recipe_stage(
    cfg: RecipeConfig,
    stage: str,
    upstream: str | None = None,
    data: DataConfig | None = None,
    extra: dict | None = None,
) -> tuple[StageSpec, RecipeConfig]:
    """(spec, normalised config) of a training stage of recipe ``cfg``; ``extra`` joins the hashed
    config (e.g. the DP section) without entering the RecipeConfig. The spec's config has no
    test-time keys (:func:`without_test_time`); the returned RecipeConfig keeps the recipe's."""
    scfg = stage_config(cfg, stage, data)
    hashed = without_test_time({**to_dict(scfg), **(extra or {})})
    return StageSpec(stage, hashed, upstream), scfg


def read_stage(folder: Path) -> dict | None:
    """``stage.json`` of a stage folder, or None."""
    path = Path(folder) / STAGE_FILE
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError:
        return None


def finished_output(folder: Path) -> Path | None:
    """The final output of a finished stage folder (None while unfinished)."""
    record = read_stage(folder)
    if not record or not record.get("complete"):
        return None
    out = Path(folder) / record["output"]
    return out if out.exists() else None


def validation_metrics(folder: Path) -> dict[str, float]:
    """Last value of every ``val/*`` metric in the stage's ``metrics.csv`` (empty if none)."""
    path = Path(folder) / "metrics.csv"
    if not path.is_file():
        return {}
    last: dict[str, float] = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            if row.get("name", "").startswith("val/"):
                last[row["name"]] = float(row["value"])
    return last


@dataclass
class StageResult:
    """What running (or reusing) a stage gave."""

    spec: StageSpec
    folder: Path  # <stages root>/<stage>/<hash>
    output: Path  # the final checkpoint (or dataset folder for "render")
    reused: bool  # True when the stage was already finished before this call
    seconds: float  # time spent in this call (waiting for another run's lock included)
    metrics: dict  # final validation metrics from metrics.csv (training stages)

    def record(self) -> dict:
        """The entry ``run.json`` keeps for this step."""
        return {
            "output": str(self.output),
            "stage_dir": str(self.folder),
            "hash": self.spec.hash,
            "upstream": self.spec.upstream,
            "reused": self.reused,
            "seconds": round(self.seconds, 1),
            "metrics": self.metrics,
        }


def run_stage(
    spec: StageSpec, stages_root: str | Path, train: Callable[[Path, bool], Path]
) -> StageResult:
    """Reuse the finished stage ``spec`` in ``stages_root``, or run ``train(folder, resume)`` in it.

    ``train`` returns the stage's final output (a path inside ``folder``); ``resume`` is True when
    the folder already holds checkpoints from an interrupted run.
    """
    t0 = time.perf_counter()
    folder = spec.folder(stages_root)
    folder.mkdir(parents=True, exist_ok=True)
    with folder_lock(folder / ".lock", f"{spec.stage} {spec.hash}"):
        done = finished_output(folder)
        if done is not None:
            return StageResult(
                spec,
                folder,
                done,
                True,
                time.perf_counter() - t0,
                read_stage(folder).get("metrics", {}),
            )
        record = {
            "stage": spec.stage,
            "hash": spec.hash,
            "upstream": spec.upstream,
            "config": spec.config,
            "complete": False,
        }
        atomic_write_text(
            folder / STAGE_FILE, json.dumps(record, indent=2, sort_keys=True, default=str)
        )
        output = Path(train(folder, (folder / "checkpoints").exists()))
        metrics = validation_metrics(folder)
        record.update(
            complete=True,
            output=os.path.relpath(output.resolve(), folder.resolve()),
            metrics=metrics,
            finished=time.strftime("%Y-%m-%dT%H:%M:%S"),
        )
        atomic_write_text(
            folder / STAGE_FILE, json.dumps(record, indent=2, sort_keys=True, default=str)
        )
    return StageResult(
        spec, folder, folder / record["output"], False, time.perf_counter() - t0, metrics
    )


def link_stage(run_dir: Path, name: str, folder: Path) -> None:
    """``<run>/<name>`` -> the stage folder (a relative symlink), unless a real folder is there."""
    link = Path(run_dir) / name
    if link.exists() and not link.is_symlink():
        return
    target = os.path.relpath(Path(folder).resolve(), Path(run_dir).resolve())
    with contextlib.suppress(OSError):  # no symlinks on this filesystem: run.json has the folder
        atomic_symlink(target, link)
