"""Settings added later at their neutral value: out of the stage hash, filled in on resume."""

import pytest
import torch

from motif_rl.checkpoint import CheckpointError, CheckpointManager
from motif_rl.config import load_recipe
from motif_rl.config.neutral import NEUTRAL_DEFAULTS, with_neutral, without_neutral
from motif_rl.recipes.stages import recipe_stage
from motif_rl.train.resume import load_resume_checkpoint

# the Stage III training settings among them (policy.<name>)
POLICY_NEUTRAL = {
    k.split(".")[1]: v
    for k, v in NEUTRAL_DEFAULTS.items()
    if k.startswith("policy.") and k.count(".") == 1
}


def test_neutral_values_are_dropped_and_restored_other_values_kept():
    cfg = {"policy": {"ema": False, "ema_power": 0.75, "ema_max_decay": 0.9999, "motif": "x"}}
    assert without_neutral(cfg) == {"policy": {"motif": "x"}}
    assert with_neutral(without_neutral(cfg)) == cfg
    on = {"policy": {"ema": True, "ema_power": 0.75, "motif": "x"}}
    assert without_neutral(on) == {"policy": {"ema": True, "motif": "x"}}
    assert with_neutral({"data": {}}) == {"data": {}}  # no policy section: nothing invented


def test_a_new_setting_at_its_neutral_value_keeps_the_stage_hash():
    cfg = load_recipe("sim-interleaved-cpu")
    spec = recipe_stage(cfg, "policy")[0]
    # hashed as the code before these settings hashed it: without them
    assert not set(spec.config["policy"]) & set(POLICY_NEUTRAL)
    ema = recipe_stage(load_recipe("sim-interleaved-cpu", ["policy.ema=true"]), "policy")[0]
    assert ema.hash != spec.hash and ema.config["policy"]["ema"] is True
    # upstream stages never see a policy setting
    assert recipe_stage(cfg, "predictor")[0].hash == recipe_stage(
        load_recipe("sim-interleaved-cpu", ["policy.ema=true"]), "predictor"
    )[0].hash


def _old_checkpoint(root):
    ckpts = CheckpointManager(root, keep=1)
    ckpts.save(
        4,
        config={"policy": {"motif": "predicted"}, "device": "cpu"},  # written before policy.ema
        model_state={"toy.w": torch.zeros(1)},
        normalization={},
        manifest={"stage": "toy"},
        train_state={"step": 4},
    )
    return ckpts


def test_a_checkpoint_from_before_a_setting_resumes_at_its_neutral_value(tmp_path):
    ckpts = _old_checkpoint(tmp_path)
    now = {"policy": {"motif": "predicted", **POLICY_NEUTRAL}}
    latest, _ = load_resume_checkpoint(ckpts, {**now, "device": "cpu"}, ())
    assert latest.name == "step_00000004"
    now["policy"]["ema"] = True
    with pytest.raises(CheckpointError, match=r"policy\.ema: False in checkpoint, True here"):
        load_resume_checkpoint(ckpts, {**now, "device": "cpu"}, ())


def test_the_run_folder_ignores_neutral_values_only():
    from motif_rl.recipes.pipeline import run_dir_for

    base = run_dir_for(load_recipe("quickstart"))
    assert run_dir_for(load_recipe("quickstart", ["policy.actor.weights=auto"])) == base
    assert run_dir_for(load_recipe("quickstart", ["policy.actor.weights=raw"])) != base
    assert run_dir_for(load_recipe("quickstart", ["policy.ema=true"])) != base
