"""Recipes: every recipe loads; the quickstart runs end to end with tiny overrides."""

import json

import pytest

from motif_rl.config import list_recipes, load_recipe
from motif_rl.recipes.pipeline import RecipeRun, run_dir_for

TINY = [
    "data.source=synthetic",
    "data.synthetic_min_steps=40",
    "data.synthetic_max_steps=50",
    "tokenizer.train.max_steps=2",
    "tokenizer.train.batch_size=8",
    "predictor.train.max_steps=2",
    "predictor.train.batch_size=8",
    "policy.train.max_steps=2",
    "policy.train.batch_size=8",
    "run.eval_episodes=1",
    "run.eval_video=0",
    "run.eval_pairs=panda:PushCube,widowxai:PickCube",
]


@pytest.mark.parametrize("name", list_recipes())
def test_every_recipe_loads(name):
    cfg = load_recipe(name)
    assert cfg.name and cfg.data.allocation


def test_run_dir_depends_on_the_config():
    a, b = load_recipe("quickstart"), load_recipe("quickstart", ["data.shots=3"])
    assert run_dir_for(a) == run_dir_for(load_recipe("quickstart")) != run_dir_for(b)


@pytest.mark.sim
def test_quickstart_end_to_end_with_tiny_overrides_then_resumes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # synthetic data, runs/ and caches stay in the test's folder
    cfg = load_recipe("quickstart", TINY)
    run_dir = run_dir_for(cfg, tmp_path / "runs")
    results = RecipeRun(cfg, run_dir, progress=False).run()
    assert set(results["pairs"]) == {"panda/PushCube", "widowxai/PickCube"}
    assert results["pairs"]["panda/PushCube"]["few"] is True
    record = json.loads((run_dir / "run.json").read_text())
    assert set(record["steps"]) == {"tokenizer", "predictor", "policy", "eval"}  # synthetic data: no demos step
    finished = run_dir / "eval" / "pairs" / "panda__PushCube.json"
    before = finished.stat().st_mtime_ns
    # Rerun: every stage is complete, so nothing trains again and finished pairs stay.
    again = RecipeRun(cfg, run_dir, progress=False).run()
    assert again["pairs"].keys() == results["pairs"].keys()
    assert finished.stat().st_mtime_ns == before
