"""Held-out analysis of a trained Stage II predictor (``motif-rl analyze predictor CKPT``).

Loads the checkpoint (``load_predictor``: context encoder, resampler, its copy of the frozen
Stage I tokenizer), rebuilds the held-out window source from the data config the checkpoint
recorded (the episodes after each pair's kept ones, ``data.val_fraction``; the same windows
training validated on), and runs ``evaluate_predictor`` on it: groups ``all``, ``full``,
``few``, then ``<robot>``, ``<robot>/full`` and ``<robot>/few`` for each robot of the data (see
``motif_rl.predictor.metrics``). Writes ``analysis.json``::

    {"checkpoint", "step", "split", "seed", "dataset_dir", "overrides",
     "metrics": {group: {loss_pred, mse, code_accuracy, majority_code_accuracy, windows}}}

Only the data (``data.*``, e.g. a moved ``data.dataset_dir``) and the vision weights path
(``predictor.encoders.vision_weights``) can be overridden: the model is the checkpoint's.
"""

from __future__ import annotations

import json
from pathlib import Path

from motif_rl.checkpoint import CONFIG_FILE, MANIFEST_FILE, CheckpointError, resolve_checkpoint
from motif_rl.config import DataConfig, RecipeConfig
from motif_rl.config.overrides import ConfigError, from_dict, parse_overrides, set_dotted
from motif_rl.config.predictor import PredictorStageConfig
from motif_rl.io import atomic_write_json

VISION_WEIGHTS_KEY = "predictor.encoders.vision_weights"


def predictor_checkpoint(path: str | Path) -> Path:
    """The predictor checkpoint dir of ``path`` (a checkpoint or a stage/run dir); a checkpoint
    of another stage is refused with the command that analyses it."""
    resolved = resolve_checkpoint(path)
    try:
        stage = json.loads((resolved / MANIFEST_FILE).read_text()).get("stage")
    except (OSError, ValueError):
        stage = None  # load_predictor names what is missing or broken
    if stage is not None and stage != "predictor":
        hint = "; analyse it with `motif-rl analyze tokenizer`" if stage == "tokenizer" else ""
        raise CheckpointError(
            f"{resolved} is a {stage!r} checkpoint, not a Stage II predictor checkpoint: give "
            f"a predictor checkpoint or stage dir (e.g. runs/<recipe>/predictor){hint}"
        )
    return resolved


def stage_dir(checkpoint: Path) -> Path:
    """The stage/run folder holding ``checkpoint`` (``<stage>/checkpoints/step_N``), else
    the checkpoint dir itself."""
    return checkpoint.parent.parent if checkpoint.parent.name == "checkpoints" else checkpoint


def analysis_config(
    config: dict, overrides: list[str] | tuple[str, ...] = ()
) -> tuple[DataConfig, PredictorStageConfig]:
    """The checkpoint's ``config.json`` -> (data config, predictor section), with the allowed
    ``key=value`` overrides applied."""
    import copy

    config = copy.deepcopy(config)
    for key, value in parse_overrides(list(overrides)):
        if not (key.startswith("data.") or key == VISION_WEIGHTS_KEY):
            raise ConfigError(
                f"override {key!r} cannot change a trained predictor: `analyze predictor` takes "
                f"only data.* keys (e.g. data.dataset_dir=DIR) and {VISION_WEIGHTS_KEY}"
            )
        section = "data" if key.startswith("data.") else "predictor"
        set_dotted({section: config[section]}, RecipeConfig, key, value)
    data = from_dict(DataConfig, config["data"], prefix="data.")
    pcfg = from_dict(PredictorStageConfig, config["predictor"], prefix="predictor.")
    return data, pcfg


def held_out_source(
    data: DataConfig,
    cameras: list[str] | None,
    progress: bool = False,
    gripper_channel: bool = False,
):
    """(Stage II window source of the held-out episodes, split label); the training split when
    ``data.val_fraction`` is 0 (labelled so). ``gripper_channel``: the tokenizer's."""
    from motif_rl.data.sources import WindowSource, check_cameras, dataset_folder, load_split

    subset = "val" if data.val_fraction > 0 else "train"
    dataset = load_split(data, subset, progress=progress)
    if cameras:
        check_cameras(dataset, cameras, dataset_folder(data))
    label = "val" if subset == "val" else "train (data.val_fraction=0: no held-out episodes)"
    source = WindowSource(
        dataset, data, "predictor", include_rgb=bool(cameras), gripper_channel=gripper_channel
    )
    return source, label


def analyze_predictor(
    checkpoint: str | Path,
    out_dir: str | Path | None = None,
    num_windows: int = 2048,
    seed: int = 0,
    overrides: list[str] | tuple[str, ...] = (),
    progress: bool = False,
) -> dict:
    """Evaluate a predictor checkpoint on its held-out windows; writes ``out_dir/analysis.json``
    (default ``<stage dir>/analysis``) and returns the report (+ ``files``)."""
    from motif_rl.predictor.loss import MotifPredictorLoss
    from motif_rl.predictor.metrics import evaluate_predictor
    from motif_rl.predictor.pretrained import load_predictor

    if num_windows < 1:
        raise ValueError(f"--windows must be >= 1, got {num_windows}")
    path = predictor_checkpoint(checkpoint)
    if not (path / CONFIG_FILE).is_file():
        raise CheckpointError(f"checkpoint {path} is incomplete: missing {CONFIG_FILE}")
    config = json.loads((path / CONFIG_FILE).read_text())
    data, pcfg = analysis_config(config, overrides)
    given = any(w.startswith("data.dataset_dir=") for w in overrides)
    if data.source == "demos" and not Path(data.dataset_dir).is_dir():
        where = "given" if given else f"recorded in {path / CONFIG_FILE}"
        raise CheckpointError(
            f"the predictor's dataset data.dataset_dir={data.dataset_dir!r} ({where}) does not "
            "exist: point to the demonstrations it was trained on with --dataset DIR (or "
            "data.dataset_dir=DIR)"
        )
    context, predictor, tokenizer, ckpt = load_predictor(
        path, vision_weights=pcfg.encoders.vision_weights
    )
    cameras = pcfg.encoders.cameras if pcfg.encoders.vision != "none" else None
    source, split = held_out_source(data, cameras, progress, tokenizer.cfg.gripper_channel)
    loss_module = MotifPredictorLoss(context, predictor, tokenizer)

    metrics = evaluate_predictor(
        loss_module,
        source,
        data.allocation,
        num_windows=num_windows,
        batch_size=min(256, max(2, num_windows)),
        seed=seed,
        progress=progress,
    )
    report = {
        "checkpoint": str(ckpt.path),
        "step": ckpt.manifest.get("step"),
        "split": split,
        "seed": seed,
        "dataset_dir": str(data.dataset_dir) if data.source == "demos" else "synthetic",
        "overrides": list(overrides),
        "metrics": metrics,
    }
    out = Path(out_dir) if out_dir is not None else stage_dir(ckpt.path) / "analysis"
    atomic_write_json(out / "analysis.json", report, indent=2)
    return {**report, "files": [str(out / "analysis.json")]}


def format_analysis(report: dict) -> str:
    """The metrics table plus each group's share of the windows and where the report went."""
    from motif_rl.predictor.metrics import format_metrics

    metrics = report["metrics"]
    total = metrics["all"]["windows"]
    table = format_metrics(metrics).splitlines()
    lines = [
        f"checkpoint {report['checkpoint']} (step {report['step']}), split {report['split']}, "
        f"seed {report['seed']}",
        f"{table[0]} {'share':>6}",
    ]
    for row, m in zip(table[1:], metrics.values()):
        lines.append(f"{row:<{len(table[0])}} {m.get('windows', 0) / max(total, 1):>6.1%}")
    lines += [f"wrote {f}" for f in report.get("files", [])]
    return "\n".join(lines)
