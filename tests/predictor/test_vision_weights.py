"""Stage II with DINOv2 weights from a local folder: a bad folder stops training before anything
is written, the manifest fingerprints the weights, and a re-load refuses a moved or other folder
with the override that fixes it."""

import shutil
import sys
from pathlib import Path

import pytest
import torch

from motif_rl.checkpoint import CheckpointError, load_checkpoint
from motif_rl.cli import main
from motif_rl.config import load_recipe
from motif_rl.encoders.frozen import WeightsFolderError
from motif_rl.predictor.pretrained import load_predictor
from motif_rl.train.predictor import train_predictor

sys.path.insert(0, str(Path(__file__).parents[1] / "encoders"))
from conftest import tiny_dinov2  # noqa: E402

VISION = [
    "predictor.encoders.vision=dinov2",
    "predictor.encoders.image_size=28",
    "predictor.encoders.cameras=[rgb_base]",
    "predictor.train.max_steps=1",
]


def _train(env, out, folder):
    cfg = load_recipe(
        "cpu", env["overrides"] + VISION + [f"predictor.encoders.vision_weights={folder}"]
    )
    return train_predictor(
        cfg, cfg.predictor, out, tokenizer_checkpoint=env["tokenizer"], progress=False
    )


def _partial(tmp_path):
    folder = tmp_path / "partial"
    tiny_dinov2().save_pretrained(folder)
    (folder / "model.safetensors").unlink()  # an interrupted copy: config.json only
    return folder


@pytest.mark.parametrize(
    "make, says",
    [
        (lambda tmp: tmp / "nowhere", "does not exist"),
        (_partial, "is incomplete: it lacks the weights (model.safetensors)"),
    ],
)
def test_a_bad_folder_stops_stage2_before_anything_is_written(stage2_env, tmp_path, make, says):
    folder = make(tmp_path)
    with pytest.raises(WeightsFolderError) as info:
        _train(stage2_env, tmp_path / "run", folder)
    msg = str(info.value)
    assert str(folder) in msg and says in msg
    assert "\n    hf download facebook/dinov2-base" in msg
    assert "set predictor.encoders.vision_weights=" in msg
    assert not (tmp_path / "run").exists()


def test_cli_refuses_a_bad_folder_before_creating_out(stage2_env, tmp_path, capsys):
    words = ["train", "predictor", "--recipe", "cpu", "--tokenizer", str(stage2_env["tokenizer"])]
    words += ["--out", str(tmp_path / "out"), "--no-progress", *stage2_env["overrides"], *VISION]
    rc = main([*words, f"predictor.encoders.vision_weights={tmp_path / 'nowhere'}"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith(f"error: DINOv2 weights folder {tmp_path / 'nowhere'}")
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_the_manifest_fingerprints_the_folder_and_a_reload_checks_it(stage2_env, tmp_path, capsys):
    folder = tmp_path / "dinov2-base"
    tiny_dinov2().save_pretrained(folder)
    final = _train(stage2_env, tmp_path / "run", folder)
    manifest = load_checkpoint(final).manifest
    vision = manifest["encoders"]["parts"]["vision"]
    assert vision["source"] == str(folder) and len(vision["params_sha256"]) == 64
    assert manifest["frozen_sha256"]["context.vision.backbone"] == vision["params_sha256"]
    load_predictor(final)  # from the recorded folder

    # moved: the error names the checkpoint, what it recorded and the override
    moved = tmp_path / "models" / "dinov2-base"
    moved.parent.mkdir()
    shutil.move(folder, moved)
    with pytest.raises(WeightsFolderError) as info:
        load_predictor(final)
    msg = str(info.value)
    assert msg.startswith(f"{final} needs the frozen DINOv2 weights it was trained with (sha256 ")
    assert f"of {str(folder)!r}" in msg and "pass predictor.encoders.vision_weights=DIR" in msg
    assert f"DINOv2 weights folder {folder} does not exist" in msg
    words = ["analyze", "predictor", str(final), "--windows", "8", "--no-progress"]
    words += ["--out", str(tmp_path / "ana")]
    capsys.readouterr()  # drop save_pretrained's progress bars
    assert main(words) == 1  # the CLI prints the same message, no traceback
    err = capsys.readouterr().err
    assert (
        err.startswith(f"error: {final} needs the frozen DINOv2 weights") and "Traceback" not in err
    )
    assert main([*words, f"predictor.encoders.vision_weights={moved}"]) == 0
    context, _, _, _ = load_predictor(final, vision_weights=str(moved))
    assert (
        context.parts["vision"].image_encoder.identity()["params_sha256"] == vision["params_sha256"]
    )

    # a folder at the recorded path holding other weights (another size or revision): refused
    other = tiny_dinov2()
    with torch.no_grad():
        other.embeddings.cls_token.add_(1.0)
    other.save_pretrained(folder)
    with pytest.raises(CheckpointError) as info:
        load_predictor(final)
    msg = str(info.value)
    assert f"loaded from {str(folder)!r} are not the ones {final} was trained with" in msg
    assert f"{vision['params_sha256'][:12]}... of {str(folder)!r} in its manifest" in msg
    assert "point predictor.encoders.vision_weights (vision_weights= in load_predictor)" in msg


def test_a_resume_with_other_frozen_weights_in_the_folder_is_refused(stage2_env, tmp_path):
    folder = tmp_path / "dinov2-base"
    tiny_dinov2().save_pretrained(folder)
    out = tmp_path / "run"
    final = _train(stage2_env, out, folder)
    before = sorted(p.name for p in (out / "checkpoints").iterdir())
    other = tiny_dinov2()
    with torch.no_grad():
        other.embeddings.cls_token.add_(1.0)
    other.save_pretrained(folder)  # the same path now holds other weights
    cfg = load_recipe(
        "cpu", stage2_env["overrides"] + VISION + [f"predictor.encoders.vision_weights={folder}"]
    )
    with pytest.raises(CheckpointError) as info:
        train_predictor(
            cfg,
            cfg.predictor,
            out,
            tokenizer_checkpoint=stage2_env["tokenizer"],
            resume=True,
            progress=False,
        )
    msg = str(info.value)
    assert "was trained with other frozen encoder weights (context.vision.backbone" in msg
    assert "point predictor.encoders.vision_weights at the weights it was trained with" in msg
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == before
    assert load_checkpoint(final).manifest["step"] == 1
