"""The recipe's demos step generates the allocated pairs only, not robots x tasks."""

import itertools

import pytest

from motif_rl.config import load_recipe
from motif_rl.recipes.pipeline import RecipeRun, demo_jobs


def _made(jobs):
    return {p for robots, tasks in jobs for p in itertools.product(robots, tasks)}


def test_jobs_make_exactly_the_pairs():
    two = [("panda", "PushCube"), ("xarm6", "PickCube")]  # robots x tasks would be 4 pairs
    assert _made(demo_jobs(two)) == set(two)
    sparse = [("panda", "PushCube"), ("panda", "PullCube"), ("xarm6", "PushCube")]
    assert _made(demo_jobs(sparse)) == set(sparse)


def test_a_full_table_is_one_generator_run():
    robots, tasks = ["panda", "xarm6", "widowxai"], ["PushCube", "PullCube", "PickCube"]
    assert demo_jobs(list(itertools.product(robots, tasks))) == [(robots, tasks)]


@pytest.fixture
def generated(monkeypatch):
    """Records the GenerateConfig of every generator run (nothing is simulated)."""
    import motif_rl.demos.generate as gen

    runs = []
    monkeypatch.setattr(gen, "generate", lambda cfg: runs.append(cfg) or {})
    return runs


def test_demos_step_generates_only_the_two_allocated_pairs(tmp_path, generated):
    cfg = load_recipe(
        "quickstart",
        [
            "data.allocation={panda: {PushCube: few}, xarm6: {PickCube: full}}",
            f"data.dataset_dir={tmp_path / 'demos'}",
        ],
    )
    RecipeRun(cfg, tmp_path / "runs" / "q" / "h", progress=False).demos()
    made = {p for c in generated for p in itertools.product(c.robots, c.tasks)}
    assert made == {("panda", "PushCube"), ("xarm6", "PickCube")}
    assert all(c.num == cfg.data.full_demos + cfg.run.demo_extra for c in generated)
