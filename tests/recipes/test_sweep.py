"""``motif-rl sweep``: argument checks, and a small grid that ends in one comparison report."""

import json

import pytest

from motif_rl.cli import main
from motif_rl.recipes.sweep import SweepError, parse_recipes, parse_shots, plan_sweep, sweep_dir_for


def test_unknown_recipes_list_the_known_ones(capsys):
    with pytest.raises(
        SweepError,
        match=r"unknown recipe\(s\) nope; known recipes: .*no-motif.*sim-interleaved-cpu",
    ):
        parse_recipes("sim-interleaved-cpu,nope")
    assert main(["sweep", "--recipes", "nope", "--shots", "1"]) == 2
    assert "known recipes" in capsys.readouterr().err


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty"),
        ("1,x", "not an integer"),
        ("0", ">= 1"),
        ("1,3,1", "twice"),
        ("2.5", "not an integer"),
    ],
)
def test_bad_shot_values_are_refused(text, message):
    with pytest.raises(SweepError, match=message):
        parse_shots(text)


def test_shots_parse_in_order():
    assert parse_shots("1, 3,5,10,50") == [1, 3, 5, 10, 50]


def test_plan_checks_every_cell_before_running(tmp_path):
    with pytest.raises(SweepError, match="data.shots is set by --shots"):
        plan_sweep(["no-motif"], [1], ["data.shots=3"], tmp_path)
    with pytest.raises(
        SweepError,
        match=r"sim-interleaved-cpu K=60: data.shots=60.*data.full_demos \+ run.demo_extra = 55",
    ):
        plan_sweep(["sim-interleaved-cpu", "no-motif"], [5, 60], [], tmp_path)
    with pytest.raises(SweepError, match="run.eval=false"):
        plan_sweep(["no-motif"], [1], ["run.eval=false"], tmp_path)
    with pytest.raises(SweepError, match="unknown config key .run.eval_episode."):
        plan_sweep(["no-motif"], [1], ["run.eval_episode=3"], tmp_path)
    cells = plan_sweep(["sim-interleaved-cpu", "diffusion-policy"], [1, 5], [], tmp_path)
    assert [(c.recipe, c.shots) for c in cells] == [
        ("sim-interleaved-cpu", 1),
        ("sim-interleaved-cpu", 5),
        ("diffusion-policy", 1),
        ("diffusion-policy", 5),
    ]
    assert cells[2].dp is not None and cells[0].dp is None and len({c.run_dir for c in cells}) == 4
    assert sweep_dir_for(cells, tmp_path) == sweep_dir_for(
        plan_sweep(["sim-interleaved-cpu", "diffusion-policy"], [1, 5], [], tmp_path), tmp_path
    )
    assert sweep_dir_for(cells, tmp_path).parent == tmp_path / "sweep"


@pytest.mark.sim
def test_sweep_runs_the_grid_and_writes_one_comparison_report(smoke_overrides, runs_root, capsys):
    words = [w for w in smoke_overrides["sim-interleaved-cpu"] if not w.startswith("data.shots=")]
    # K=1: the cells are the smoke runs' (already finished when those ran first: then only the
    # report is new)
    args = [
        "sweep",
        "--recipes",
        "sim-interleaved-cpu,no-motif",
        "--shots",
        "1",
        "--runs-dir",
        str(runs_root),
        "--no-progress",
        *words,
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    cells = plan_sweep(["sim-interleaved-cpu", "no-motif"], [1], words, runs_root)
    report = sweep_dir_for(cells, runs_root)
    assert f"report: {report}" in out
    record = json.loads((report / "sweep.json").read_text())
    assert [(c["recipe"], c["shots"], c["status"], c["run_dir"]) for c in record["cells"]] == [
        ("sim-interleaved-cpu", 1, "done", str(cells[0].run_dir)),
        ("no-motif", 1, "done", str(cells[1].run_dir)),
    ]
    for name in (
        "comparison.md",
        "comparison.csv",
        "comparison.json",
        "success_vs_k.png",
        "pairs_K1.png",
    ):
        assert (report / name).is_file(), name
    runs = json.loads((report / "comparison.json").read_text())["runs"]
    assert sorted((r["method"], r["shots"]) for r in runs) == [
        ("no-motif", 1),
        ("sim-interleaved-cpu", 1),
    ]
    assert "| no-motif |" in (report / "comparison.md").read_text()
    # Rerun: every cell is finished, so it only rewrites the report.
    assert main(args) == 0
    assert "2/2 cells finished" in capsys.readouterr().out
