import pytest

from motif_rl.config import ConfigError, load_recipe
from motif_rl.config.predictor import EncoderConfig, PerceiverConfig


def test_paper_and_cpu_sections():
    paper = load_recipe("paper").predictor
    assert (
        paper.model.dim,
        paper.model.depth,
        paper.model.heads,
        paper.model.dim_head,
        paper.model.num_latents,
    ) == (512, 6, 8, 64, 16)
    assert (
        paper.encoders.vision,
        paper.encoders.language,
        paper.train.batch_size,
        paper.train.epochs,
    ) == ("dinov2", "t5", 128, 30)
    cfg = load_recipe("cpu")
    cpu = cfg.predictor
    assert cfg.name == "cpu"
    assert cpu.encoders.state and cpu.encoders.vision == "none" and cpu.encoders.language == "fixed"
    assert cpu.model.dim == 64 and cpu.model.num_latents == 16


def test_overrides_reach_both_sections_and_unknown_keys_are_named():
    cfg = load_recipe(
        "cpu", ["predictor.model.depth=3", "predictor.encoders.language=minilm", "data.shots=3"]
    )
    p = cfg.predictor
    assert p.model.depth == 3 and p.encoders.language == "minilm" and cfg.data.shots == 3
    with pytest.raises(ConfigError, match="predictor.model.depht"):
        load_recipe("cpu", ["predictor.model.depht=3"])
    with pytest.raises(ConfigError, match="predictor.encoders.language must be one of"):
        load_recipe("cpu", ["predictor.encoders.language=bert"])


def test_a_recipe_with_its_own_predictor_section(tmp_path, monkeypatch):
    (tmp_path / "presets").mkdir()
    from motif_rl.config.loader import recipes_dir

    for name in ("paper", "cpu"):
        (tmp_path / "presets" / f"{name}.yaml").write_text(
            (recipes_dir() / "presets" / f"{name}.yaml").read_text()
        )
    (tmp_path / "mine.yaml").write_text("base: cpu\npredictor:\n  model:\n    depth: 4\n")
    monkeypatch.setenv("MOTIF_RECIPES_DIR", str(tmp_path))
    p = load_recipe("mine").predictor
    assert p.model.depth == 4 and p.model.dim == 64  # cpu preset below, recipe on top


def test_config_checks():
    with pytest.raises(ValueError, match="depth must be >= 1"):
        PerceiverConfig(depth=0)
    with pytest.raises(ValueError, match="cameras must be among"):
        EncoderConfig(cameras=["rgb_top"])


def test_cli_trains_and_reports(stage2_env, tmp_path, capsys):
    from motif_rl.train.cli import _main as motif_rl_main

    def _main(words):  # motif-rl train predictor ...
        return motif_rl_main(["train", *words])

    rc = _main(
        [
            "predictor",
            "--recipe",
            "cpu",
            "--tokenizer",
            str(stage2_env["tokenizer"]),
            "--out",
            str(tmp_path),
            "--no-progress",
            *stage2_env["overrides"],
            "predictor.train.max_steps=1",
        ]
    )
    assert rc == 0 and (tmp_path / "eval.json").is_file()
    assert (
        _main(
            ["predictor", "--recipe", "cpu", "--out", str(tmp_path / "b"), "predictor.model.nope=1"]
        )
        == 2
    )
    rc = _main(
        [
            "predictor",
            "--recipe",
            "cpu",
            "--tokenizer",
            str(tmp_path / "missing"),
            "--out",
            str(tmp_path / "c"),
            *stage2_env["overrides"],
        ]
    )
    assert rc == 1 and "does not exist" in capsys.readouterr().err
