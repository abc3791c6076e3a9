"""``motif-rl config show``: every field's value, help and source (default / preset / recipe /
override); ``train <stage> --help`` lists the stage's fields."""

import pytest

from motif_rl.config.help import field_help
from motif_rl.config.overrides import ConfigError
from motif_rl.config.show import format_lines, resolve, source_of


def _by_key(lines):
    return {ln.key: ln for ln in lines}


def test_sources_and_help_of_a_recipe_with_an_override():
    from motif_rl.config import DataConfig

    lines = _by_key(resolve("quickstart", ["data.shots=5", "tokenizer.train.lr=0.001"]))
    assert lines["data.shots"].value == 5 and lines["data.shots"].source == "override"
    assert lines["tokenizer.train.lr"].source == "override"
    assert lines["data.dataset_dir"].source == "recipe:quickstart"
    assert lines["device"].value == "cpu" and lines["device"].source == "preset:cpu"
    assert lines["data.num_workers"].source == "default"
    assert lines["name"].value == "quickstart"
    assert lines["data.shots"].help == field_help(DataConfig)["shots"]
    assert "K" in lines["data.shots"].help
    assert any(k.startswith("baseline_dp.") for k in lines)
    # every leaf has its help text (the field comments are the source)
    assert all(ln.help for ln in lines.values()), [k for k, ln in lines.items() if not ln.help]


def test_the_most_derived_file_wins():
    chain = [("preset:paper", {"data": {"shots": 5}}), ("recipe:x", {"data": {"shots": 3}})]
    assert source_of("data.shots", chain, []) == "recipe:x"
    assert source_of("data.window_size", chain, []) == "default"
    assert source_of("data.allocation", chain, ["data.allocation.panda.PushCube"]) == "override"


def test_table_and_prefix_filter():
    text = format_lines(resolve("quickstart", ["data.shots=7"]), only="data")
    rows = text.splitlines()
    assert all(r.startswith("data.") for r in rows)
    shots = next(r for r in rows if r.startswith("data.shots = 7"))
    assert "[override]" in shots and "first K demonstrations" in shots
    with pytest.raises(ConfigError, match="no field matches"):
        format_lines(resolve("quickstart"), only="nope")


def test_cli_prints_the_table_and_rejects_bad_overrides(capsys):
    from motif_rl.cli import main

    assert main(["config", "show", "--recipe", "quickstart", "--only", "run"]) == 0
    out = capsys.readouterr().out
    assert "run.eval_episodes = 10" in out and "[recipe:quickstart]" in out
    assert main(["config", "show", "--recipe", "quickstart", "data.nope=1"]) == 2
    assert "error:" in capsys.readouterr().err


def test_train_help_lists_the_stage_fields(capsys):
    from motif_rl.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "tokenizer", "--help"])
    out = capsys.readouterr().out
    assert "fields of this stage" in out
    assert "tokenizer.model.codebook_size = 128" in out and "codebook vectors" in out
    assert "policy.model" not in out
