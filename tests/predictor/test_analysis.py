"""``motif-rl analyze predictor``: held-out metrics per group and per robot of a tiny trained
predictor; refused inputs name the fix."""

import json
import shutil

import pytest

from motif_rl.cli import main
from motif_rl.config import load_recipe
from motif_rl.train.predictor import train_predictor

ROBOTS = ("panda", "xarm6", "widowxai")


@pytest.fixture(scope="module")
def tiny_predictor(stage2_env, tmp_path_factory):
    """A stage dir with a predictor trained for 2 steps on the synthetic Stage II data."""
    out = tmp_path_factory.mktemp("predictor") / "stage"
    cfg = load_recipe("cpu", stage2_env["overrides"] + ["predictor.train.max_steps=2"])
    final = train_predictor(
        cfg, cfg.predictor, out, tokenizer_checkpoint=stage2_env["tokenizer"], progress=False
    )
    return out, final


def test_writes_every_group_and_the_window_counts_add_up(tiny_predictor, capsys):
    stage, _ = tiny_predictor
    rc = main(["analyze", "predictor", str(stage), "--windows", "48", "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    report = json.loads((stage / "analysis" / "analysis.json").read_text())  # default --out
    m = report["metrics"]
    assert report["split"] == "val" and report["step"] == 2
    expected = {"all", "full", "few"} | {f"{r}{s}" for r in ROBOTS for s in ("", "/full", "/few")}
    assert set(m) == expected
    assert m["all"]["windows"] == 48
    assert m["full"]["windows"] + m["few"]["windows"] == 48
    assert sum(m[r]["windows"] for r in ROBOTS) == 48
    assert sum(m[f"{r}/few"]["windows"] for r in ROBOTS) == m["few"]["windows"]
    for r in ROBOTS:
        full, few, both = m[f"{r}/full"], m[f"{r}/few"], m[r]
        assert full["windows"] + few["windows"] == both["windows"]
        # Full and Few split each robot's windows: the means recombine exactly
        for key in ("code_accuracy", "mse"):
            parts = full[key] * full["windows"] + few.get(key, 0.0) * few["windows"]
            assert parts == pytest.approx(both[key] * both["windows"], rel=1e-5)
    out = capsys.readouterr().out
    assert "widowxai/full" in out and "share" in out and "analysis.json" in out


def test_a_tokenizer_checkpoint_is_refused(stage2_env, capsys):
    assert main(["analyze", "predictor", str(stage2_env["tokenizer"]), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "'tokenizer' checkpoint, not a Stage II predictor" in err
    assert "motif-rl analyze tokenizer" in err


def test_a_moved_dataset_is_named_and_dataset_points_to_it(tiny_predictor, tmp_path, capsys):
    _, final = tiny_predictor
    moved = tmp_path / "ckpt"
    shutil.copytree(final, moved)
    config = json.loads((moved / "config.json").read_text())
    real = config["data"]["dataset_dir"]
    config["data"]["dataset_dir"] = str(tmp_path / "gone")
    (moved / "config.json").write_text(json.dumps(config))
    args = ["analyze", "predictor", str(moved), "--windows", "16", "--no-progress"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert str(tmp_path / "gone") in err and "--dataset DIR" in err
    assert main([*args, "--dataset", real, "--out", str(tmp_path / "ana")]) == 0
    report = json.loads((tmp_path / "ana" / "analysis.json").read_text())
    assert report["dataset_dir"] == real and report["metrics"]["all"]["windows"] == 16


def test_model_overrides_are_refused(tiny_predictor, capsys):
    stage, _ = tiny_predictor
    rc = main(["analyze", "predictor", str(stage), "--no-progress", "predictor.model.dim=8"])
    assert rc == 1
    assert "only data.* keys" in capsys.readouterr().err
