"""Every recipe loads; every recipe runs end to end with tiny overrides; shared stages are
reused."""

import json

import pytest

from motif_rl.config import list_recipes, load_recipe
from motif_rl.config.loader import load_run_recipe
from motif_rl.recipes.pipeline import RecipeRun, run_dir_for
from motif_rl.recipes.stages import recipe_stage

# Presets are bases, not runs of their own:
# they must train exactly the stages of a smoke-tested recipe.
PRESET_COVERED_BY = {"cpu": "sim-interleaved-cpu", "paper": "sim-interleaved-paper"}
ONE_CHANGE = {  # baseline/ablation -> the one key it changes from sim-interleaved-cpu
    "no-motif": ("policy.motif", "none"),
    "gt-motif": ("policy.motif", "ground_truth"),
    "no-ktc": ("data.ktc", False),
    "no-nce": ("tokenizer.loss.use_nce", False),
    "no-adv": ("tokenizer.loss.use_adv", False),
    "diffusion-policy": ("run.method", "diffusion-policy"),
}


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and k != "allocation":
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


@pytest.mark.parametrize("name", list_recipes())
def test_every_recipe_loads(name):
    cfg, _ = load_run_recipe(name)
    assert cfg.name and cfg.data.allocation


@pytest.mark.parametrize("name", sorted(ONE_CHANGE))
def test_baselines_and_ablations_are_the_cpu_protocol_with_one_change(name):
    from motif_rl.config import to_dict

    base, this = (
        _flat(to_dict(load_recipe("sim-interleaved-cpu"))),
        _flat(to_dict(load_recipe(name))),
    )
    changed = {k for k in base if base[k] != this[k]} - {"name"}
    key, value = ONE_CHANGE[name]
    assert changed == {key} and this[key] == value


def test_run_dir_depends_on_the_config():
    a, b = load_recipe("quickstart"), load_recipe("quickstart", ["data.shots=1"])
    assert run_dir_for(a) == run_dir_for(load_recipe("quickstart")) != run_dir_for(b)


def test_diffusion_policy_recipe_carries_the_cpu_dp_section_and_its_overrides():
    cfg, dp = load_run_recipe("diffusion-policy", ["baseline_dp.ddim_steps=4"])
    assert cfg.run.method == "diffusion-policy" and dp.hidden_size == 128 and dp.ddim_steps == 4
    assert run_dir_for(cfg, dp=dp) != run_dir_for(cfg, dp=load_run_recipe("diffusion-policy")[1])
    with pytest.raises(ValueError, match="only apply to run.method=diffusion-policy"):
        load_run_recipe("no-motif", ["baseline_dp.ddim_steps=4"])


def test_paper_recipe_uses_the_paper_sizes_and_vision_language_encoders():
    cfg = load_recipe("sim-interleaved-paper")
    enc = cfg.predictor.encoders
    assert (enc.vision, enc.language) == ("dinov2", "t5") and enc.cameras == [
        "rgb_base",
        "rgb_wrist",
    ]
    assert (cfg.policy.model.hidden_size, cfg.policy.model.num_layers) == (
        512,
        16,
    ) and cfg.tokenizer.model.d_model == 256
    assert (
        cfg.data.allocation == load_recipe("sim-interleaved-cpu").data.allocation
        and cfg.run.eval_episodes == 50
    )

def test_rgb_quickstart_sees_no_object_poses_and_shares_the_state_quickstarts_data():
    rgb, state = load_recipe("quickstart-rgb"), load_recipe("quickstart")
    enc = rgb.predictor.encoders
    assert not enc.state and (enc.vision, enc.language) == ("cnn", "minilm")
    assert rgb.policy.model.context == "stage2"  # no policy-side task-state encoder
    assert rgb.data == state.data and rgb.run.eval_episodes == state.run.eval_episodes
    assert recipe_stage(rgb, "tokenizer")[0].hash == recipe_stage(state, "tokenizer")[0].hash
    assert recipe_stage(rgb, "predictor")[0].hash != recipe_stage(state, "predictor")[0].hash



def _check_results(results, cfg):
    assert (
        set(results["pairs"]) == {"panda/PushCube"}
        and results["pairs"]["panda/PushCube"]["few"] is True
    )
    assert results["pairs"]["panda/PushCube"]["episodes"] == 1
    assert results["metadata"]["method"] == cfg.name and results["metadata"]["shots"] == 1


@pytest.mark.sim
@pytest.mark.parametrize("name", list_recipes())
def test_recipe_runs_end_to_end_with_tiny_overrides(name, smoke_overrides, runs_root):
    if (
        name in PRESET_COVERED_BY
    ):  # a preset: same stage hashes as the recipe whose smoke run covers it
        other = PRESET_COVERED_BY[name]
        words = smoke_overrides[other]
        a, b = load_run_recipe(name, words)[0], load_run_recipe(other, words)[0]
        for stage in ("tokenizer", "predictor", "policy"):
            assert recipe_stage(a, stage)[0].hash == recipe_stage(b, stage)[0].hash, stage
        return
    assert name in smoke_overrides, (
        f"recipe {name!r} has no smoke test: add its tiny overrides to smoke_overrides in "
        "tests/recipes/conftest.py"
    )
    cfg, dp = load_run_recipe(name, smoke_overrides[name])
    run_dir = run_dir_for(cfg, runs_root, dp)
    results = RecipeRun(cfg, run_dir, progress=False, dp=dp).run()
    _check_results(results, cfg)
    # the recipe's own rollout settings act (a stage may have been trained by another run)
    applied = results["metadata"]["test_time"]
    if cfg.run.method == "diffusion-policy":
        assert applied["baseline_dp.sampler"] == dp.sampler
    else:
        assert applied["policy.actor.n_action_steps"] == cfg.policy.actor.n_action_steps
        by_robot = applied["policy.actor.n_action_steps_by_robot"]
        assert by_robot == cfg.policy.actor.n_action_steps_by_robot
    record = json.loads((run_dir / "run.json").read_text())
    steps = set(record["steps"])
    if cfg.run.method == "diffusion-policy":
        assert steps == {"demos", "baseline_dp", "eval"}
    elif name in ("sim-interleaved-paper", "quickstart-rgb"):
        assert steps == {
            "tokenizer",
            "predictor",
            "policy",
            "eval",
        }  # the synthetic images need no render step
        assert json.loads((run_dir / "eval" / "eval_run.json").read_text())["obs"] == "rgb"
    else:
        assert steps == {"demos", "tokenizer", "predictor", "policy", "eval"}
    for stage, entry in record["steps"].items():
        if (
            "hash" in entry
        ):  # content-addressed: <runs>/_stages/<stage>/<hash>, linked from the run dir
            assert entry["stage_dir"] == str(runs_root / "_stages" / stage / entry["hash"])
            assert (run_dir / stage).resolve() == (
                runs_root / "_stages" / stage / entry["hash"]
            ).resolve()
    if name == "gt-motif":  # evaluated through the expert-reference oracle
        identity = json.loads((run_dir / "eval" / "eval_run.json").read_text())
        assert identity["stage"] == "gt_motif_oracle"


@pytest.mark.sim
def test_rgb_quickstart_policy_acts_without_object_poses(smoke_overrides, runs_root):
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from motif_rl import keys
    from motif_rl.policy.actor import load_actor
    from tests.policy.test_actor import obs

    cfg, dp = load_run_recipe("quickstart-rgb", smoke_overrides["quickstart-rgb"])
    run_dir = run_dir_for(cfg, runs_root, dp)
    RecipeRun(cfg, run_dir, progress=False, dp=dp).run()  # trained here or by the smoke test
    actor = load_actor(run_dir / "policy", "panda")
    td = obs("panda", B=1)
    size = cfg.predictor.encoders.image_size
    td[keys.RGB_BASE] = torch.full((1, size, size, 3), 128, dtype=torch.uint8)
    td[keys.TASK_STATE] = torch.full_like(td[keys.TASK_STATE], float("nan"))  # never read
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        action = actor(td)[keys.ACTION]
    assert action.shape[0] == 1 and bool(torch.isfinite(action).all())


@pytest.mark.sim
def test_rerun_resumes_without_retraining_or_reevaluating(smoke_overrides, runs_root):
    cfg, dp = load_run_recipe("sim-interleaved-cpu", smoke_overrides["sim-interleaved-cpu"])
    run_dir = run_dir_for(cfg, runs_root, dp)
    first = RecipeRun(cfg, run_dir, progress=False).run()  # trained here or by the smoke test
    finished = run_dir / "eval" / "pairs" / "panda__PushCube.json"
    before = finished.stat().st_mtime_ns
    again = RecipeRun(cfg, run_dir, progress=False).run()
    record = json.loads((run_dir / "run.json").read_text())
    assert all(record["steps"][s]["reused"] for s in ("tokenizer", "predictor", "policy"))
    assert again["pairs"] == first["pairs"] and finished.stat().st_mtime_ns == before


@pytest.mark.sim
def test_recipes_share_stages_with_identical_inputs(smoke_overrides, runs_root):
    words = smoke_overrides["sim-interleaved-cpu"] + ["run.eval=false"]

    def train(name):
        cfg, dp = load_run_recipe(name, words)
        run_dir = run_dir_for(cfg, runs_root, dp)
        assert RecipeRun(cfg, run_dir, progress=False, dp=dp).run() is None
        return json.loads((run_dir / "run.json").read_text())["steps"]

    motif = train("sim-interleaved-cpu")
    tok_ckpt = motif["tokenizer"]["output"]
    mtime = (
        (runs_root / "_stages" / "tokenizer" / motif["tokenizer"]["hash"] / "stage.json")
        .stat()
        .st_mtime_ns
    )
    no_motif = train("no-motif")
    for stage in ("tokenizer", "predictor"):  # no-motif at the same K reuses MOTIF's Stage I/II
        assert no_motif[stage]["hash"] == motif[stage]["hash"] and no_motif[stage]["reused"], stage
    assert no_motif["tokenizer"]["output"] == tok_ckpt
    assert no_motif["policy"]["hash"] != motif["policy"]["hash"]
    assert (
        runs_root / "_stages" / "tokenizer" / motif["tokenizer"]["hash"] / "stage.json"
    ).stat().st_mtime_ns == mtime
    no_adv = train("no-adv")  # Stage I changed: nothing downstream is shared
    assert all(no_adv[s]["hash"] != motif[s]["hash"] for s in ("tokenizer", "predictor", "policy"))


@pytest.mark.sim
def test_render_step_adds_the_cameras_a_vision_recipe_needs(demo_dir, runs_root, tiny_encoder_dirs):
    from motif_rl.recipes.rgb import missing_cameras

    dino, t5 = tiny_encoder_dirs
    words = [
        "data.source=demos",
        f"data.dataset_dir={demo_dir}",
        "data.allocation={panda: {PushCube: full}}",
        "data.full_demos=1",
        "data.val_fraction=0",
        f"predictor.encoders.vision_weights={dino}",
        f"predictor.encoders.language_weights={t5}",
    ]
    cfg = load_recipe("sim-interleaved-paper", words)
    assert missing_cameras(demo_dir, [("panda", "PushCube")], cfg.predictor.encoders.cameras) == {
        "panda/PushCube": ["base_camera", "wrist_camera"]
    }
    run = RecipeRun(cfg, run_dir_for(cfg, runs_root), progress=False)
    rendered = run.render()
    out = rendered.output
    assert missing_cameras(out, [("panda", "PushCube")], cfg.predictor.encoders.cameras) == {}
    meta = json.loads((out / "panda" / "PushCube.json").read_text())
    assert meta["motif"]["obs"] == "rgb" and len(meta["episodes"]) == 1  # only what the split uses
    again = run.render()  # a second run finds the pair rendered
    assert again.output == out and json.loads((out / "panda" / "PushCube.json").read_text()) == meta


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_runs_dir_that_is_a_file_is_a_clear_error(tmp_path, capsys, command):
    from motif_rl.cli import main

    not_a_dir = tmp_path / "runs"
    not_a_dir.write_text("a file")
    recipe = ["--recipe", "quickstart"] if command == "run" else ["--recipes", "quickstart"]
    code = main([command, *recipe, "--runs-dir", str(not_a_dir)])
    assert code == 2
    err = capsys.readouterr().err
    assert "--runs-dir" in err and "is an existing file" in err
    assert not_a_dir.read_text() == "a file"  # nothing damaged
