"""Which Few/Full table `eval` uses: a checkpoint's own, else --allocation / --recipe, else the
paper's; `--policy random|hold` on a robot the paper does not have."""

import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import pytest
import torch

from motif_rl.cli import main
from motif_rl.eval.policies import PolicyError, eval_allocation
from motif_rl.eval.protocol import PAPER_ALLOCATION, select_pairs

TABLE = "{bot4: {PushCube: few}, panda: {PushCube: full}}"
PARSED = {"bot4": {"PushCube": "few"}, "panda": {"PushCube": "full"}}


@pytest.fixture
def bot4():
    """A fourth robot in this process (the registry is restored after the test)."""
    from motif_rl.embodiment import get_embodiment, register_embodiment

    return register_embodiment(dataclasses.replace(get_embodiment("panda"), name="bot4"))


def test_builtin_policies_default_to_the_paper_table_and_say_how_to_change_it():
    allocation, source = eval_allocation("random")
    assert allocation is None and "Table 2a" in source and "--allocation" in source


def test_allocation_option_inline_or_file(bot4, tmp_path):
    allocation, source = eval_allocation("hold", TABLE)
    assert allocation == PARSED and source == "--allocation has"
    assert select_pairs("few", allocation) == [("bot4", "PushCube")]
    (tmp_path / "a.json").write_text(json.dumps(PARSED))
    (tmp_path / "a.yaml").write_text("bot4: {PushCube: few}\npanda: {PushCube: full}\n")
    for f in ("a.json", "a.yaml"):
        assert eval_allocation("hold", str(tmp_path / f))[0] == PARSED


def test_recipe_option_takes_its_data_allocation():
    from motif_rl.config import load_recipe

    allocation, source = eval_allocation("random", recipe="quickstart")
    assert allocation == load_recipe("quickstart").data.allocation != PAPER_ALLOCATION
    assert "quickstart" in source


def test_bad_allocation_options(bot4):
    with pytest.raises(PolicyError, match="give one of them"):
        eval_allocation("hold", TABLE, "quickstart")
    with pytest.raises(PolicyError, match="expected a table"):
        eval_allocation("hold", "no-such-file.yaml")
    with pytest.raises(KeyError, match="registered robots"):
        eval_allocation("hold", "{bot5: {PushCube: few}}")
    with pytest.raises(KeyError, match="unknown task.*FlyCube"):
        eval_allocation("hold", "{bot4: {FlyCube: few}}")


def test_a_checkpoint_keeps_its_own_split(tmp_path):
    from motif_rl.checkpoint import save_checkpoint

    trained = {"panda": {"PushCube": "few"}, "xarm6": {"PushCube": "full"}}
    ckpt = save_checkpoint(
        tmp_path / "ck",
        config={},
        model_state={"w": torch.zeros(1)},
        normalization={},
        manifest={"stage": "policy", "dataset": {"allocation": trained}},
    )
    assert eval_allocation(str(ckpt))[0] == trained
    assert eval_allocation(str(ckpt), json.dumps(trained))[0] == trained  # repeating it is fine
    with pytest.raises(PolicyError, match="evaluated on its own split"):
        eval_allocation(str(ckpt), "{panda: {PushCube: full}}")


def test_cli_pair_outside_the_paper_table_names_the_fix(bot4, tmp_path, capsys):
    out = str(tmp_path / "e")
    assert main(["eval", "--policy", "hold", "--pairs", "bot4:PushCube", "--out", out]) == 1
    err = capsys.readouterr().err
    assert "bot4/PushCube" in err and "--allocation or --recipe" in err


PLUGIN = """
import dataclasses
from motif_rl.embodiment import get_embodiment, register_embodiment
register_embodiment(dataclasses.replace(get_embodiment("panda"), name="bot4", env_dir={env!r}))
"""


@pytest.mark.sim
def test_hold_policy_on_a_fourth_robot_through_the_cli(tmp_path):
    """`eval --policy hold --allocation` rolls out a plugin robot's pair (in a spawned worker)
    and reports it as the Few pair it is."""
    specs = tmp_path / "specs"
    (specs / "robots").mkdir(parents=True)
    (specs / "robots" / "bot4.yaml").write_text("robot: bot4\nlayout: {center: [0.0, 0.0]}\n")
    (tmp_path / "bot4_plugin.py").write_text(textwrap.dedent(PLUGIN.format(env=str(specs))))
    env = dict(os.environ, MOTIF_PLUGINS="bot4_plugin", PYTHONPATH=str(tmp_path))
    out = tmp_path / "eval"
    words = ["--policy", "hold", "--allocation", TABLE, "--pairs", "few", "--episodes", "1"]
    done = subprocess.run(
        [sys.executable, "-m", "motif_rl.cli", "eval", *words, "--workers", "1", "--out", out],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    results = json.loads((out / "results.json").read_text())
    assert set(results["pairs"]) == {"bot4/PushCube"}
    assert results["pairs"]["bot4/PushCube"]["few"] is True
    assert results["pairs"]["bot4/PushCube"]["episodes"] == 1
