"""data.hold_steps reaches the demo generator; demos made with another value are not "present"."""

import pytest

from motif_rl.config import load_recipe
from motif_rl.data.trajectory_file import pair_paths, write_json
from motif_rl.recipes.pipeline import RecipeRun, _demos_present


@pytest.fixture
def generated(monkeypatch):
    """Records the GenerateConfig of every generator run (nothing is simulated)."""
    import motif_rl.demos.generate as gen

    runs = []
    monkeypatch.setattr(gen, "generate", lambda cfg: runs.append(cfg) or {})
    return runs


def _recipe(tmp_path, *overrides):
    return load_recipe(
        "quickstart",
        [
            "data.allocation={panda: {PushCube: few}}",
            f"data.dataset_dir={tmp_path / 'demos'}",
            *overrides,
        ],
    )


def test_the_demos_step_forwards_data_hold_steps(tmp_path, generated):
    for k in ("0", "6"):
        cfg = _recipe(tmp_path, f"data.hold_steps={k}")
        RecipeRun(cfg, tmp_path / "runs" / k, progress=False).demos()
    assert [c.hold_steps for c in generated] == [0, 6]


def test_negative_hold_steps_is_refused(tmp_path):
    with pytest.raises(ValueError, match="data.hold_steps must be >= 0, got -2"):
        _recipe(tmp_path, "data.hold_steps=-2")


def test_demos_with_other_hold_steps_are_not_present(tmp_path):
    h5, js = pair_paths(tmp_path, "panda", "PushCube")
    h5.parent.mkdir(parents=True)
    h5.write_bytes(b"")
    meta = {"episodes": [{}] * 3, "motif": {"generation": {"base_seed": 0}}}  # an older file
    write_json(js, meta)
    assert _demos_present(tmp_path, "panda", "PushCube", 3, 0)
    assert not _demos_present(tmp_path, "panda", "PushCube", 3, 0, hold_steps=4)
    meta["motif"]["generation"]["hold_steps"] = 4
    write_json(js, meta)
    assert _demos_present(tmp_path, "panda", "PushCube", 3, 0, hold_steps=4)
    assert not _demos_present(tmp_path, "panda", "PushCube", 3, 0)
