"""``motif-rl run`` checks the pretrained weights folders before its first step: a missing
DINOv2/T5 folder is reported before demos, rendering or Stage I, and nothing is written."""

from motif_rl.cli import main


def test_run_refuses_a_missing_dinov2_folder_before_any_step(tmp_path, capsys):
    runs = tmp_path / "runs"
    missing = tmp_path / "models" / "dinov2-base"
    rc = main(
        [
            "run",
            "--recipe",
            "sim-interleaved-paper",
            "--runs-dir",
            str(runs),
            f"predictor.encoders.vision_weights={missing}",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith(f"error: DINOv2 weights folder {missing} does not exist.")
    assert "hf download facebook/dinov2-base" in err and "Traceback" not in err
    assert list(runs.iterdir()) == []  # no run folder, no run.json, no stage


def test_run_refuses_a_missing_t5_folder_too(tmp_path, capsys):
    missing = tmp_path / "t5-base"
    rc = main(
        [
            "run",
            "--recipe",
            "sim-interleaved-paper",
            "--runs-dir",
            str(tmp_path / "runs"),
            "predictor.encoders.vision=cnn",
            "predictor.encoders.image_size=64",
            f"predictor.encoders.language_weights={missing}",
        ]
    )
    assert rc == 2 and f"T5 encoder weights folder {missing} does not exist" in (
        capsys.readouterr().err
    )
