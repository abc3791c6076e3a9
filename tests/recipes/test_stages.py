"""Content-addressed stages: what their hash covers, reuse, resume, the lock, the run-dir link."""

import json
import threading
import time

import pytest

from motif_rl.config import load_recipe
from motif_rl.recipes.stages import (
    StageSpec,
    finished_output,
    link_stage,
    recipe_stage,
    run_stage,
)


def _hashes(name, words=()):
    cfg = load_recipe(name, list(words))
    tok, _ = recipe_stage(cfg, "tokenizer")
    pred, _ = recipe_stage(cfg, "predictor", tok.hash)
    pol, _ = recipe_stage(cfg, "policy", pred.hash)
    return tok.hash, pred.hash, pol.hash


def test_hash_ignores_the_name_the_run_section_and_later_stages():
    base = _hashes("sim-interleaved-cpu")
    assert (
        _hashes("sim-interleaved-cpu", ["run.eval_episodes=3", "run.label=x", "name=other"]) == base
    )
    tok, pred, pol = _hashes("sim-interleaved-cpu", ["policy.train.epochs=9"])
    assert (tok, pred) == base[:2] and pol != base[2]
    tok, pred, pol = _hashes("sim-interleaved-cpu", ["predictor.train.epochs=9"])
    assert tok == base[0] and pred != base[1] and pol != base[2]  # the upstream hash changed


def test_hash_ignores_test_time_settings_but_the_stage_keeps_them():
    base = _hashes("sim-interleaved-cpu")
    words = [
        "policy.actor.n_action_steps=4",
        "policy.actor.n_action_steps_by_robot={panda: 2}",
        "policy.actor.noise_seed=7",
        "policy.flow.inference_steps=9",
        "policy.flow.integrator=rk4",
    ]
    assert _hashes("sim-interleaved-cpu", words) == base  # they change rollouts, not weights
    assert _hashes("sim-interleaved-cpu", ["policy.flow.num_buckets=50"])[2] != base[2]
    cfg = load_recipe("sim-interleaved-cpu", words)
    spec, scfg = recipe_stage(cfg, "policy", "abc")
    assert "n_action_steps" not in spec.config["policy"]["actor"]
    assert "inference_steps" not in spec.config["policy"]["flow"]
    assert spec.config["policy"]["flow"]["num_buckets"] == cfg.policy.flow.num_buckets
    # the config the stage trains (and saves) with is the recipe's own
    assert scfg.policy.actor.n_action_steps == 4 and scfg.policy.flow.integrator == "rk4"


def test_dp_hash_ignores_its_sampler_settings():
    from motif_rl.config import DiffusionPolicyConfig
    from motif_rl.config.overrides import to_dict

    cfg = load_recipe("sim-interleaved-cpu")

    def dp_hash(**changes):
        dp = DiffusionPolicyConfig(arch="unet", **changes)
        return recipe_stage(cfg, "baseline_dp", extra={"baseline_dp": to_dict(dp)})[0].hash

    base = dp_hash()
    assert dp_hash(sampler="ddim", ddim_steps=8, n_action_steps=4, noise_seed=3) == base
    assert dp_hash(pred_horizon=8, n_action_steps=4) != base


def test_hash_covers_data_seed_and_the_stage_config():
    base = _hashes("sim-interleaved-cpu")
    for words in (
        ["data.shots=1"],
        ["seed=1"],
        ["tokenizer.model.codebook_size=64"],
        ["data.ktc=false"],
    ):
        assert _hashes("sim-interleaved-cpu", words)[0] != base[0], words


def test_relative_and_absolute_dataset_dirs_hash_the_same(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rel = _hashes("sim-interleaved-cpu", ["data.dataset_dir=demos"])
    assert _hashes("sim-interleaved-cpu", [f"data.dataset_dir={tmp_path / 'demos'}"]) == rel
    assert _hashes("sim-interleaved-cpu", [f"data.dataset_dir={tmp_path / 'other'}"])[0] != rel[0]


def test_stage_config_keeps_what_the_stage_reads():
    cfg = load_recipe("no-motif", ["run.eval_episodes=3"])
    _, tok = recipe_stage(cfg, "tokenizer")
    _, pol = recipe_stage(cfg, "policy")
    assert (
        tok.name == pol.name == "shared-stage" and tok.run.eval_episodes == 50
    )  # the RunConfig default
    assert (
        tok.policy.motif == "predicted" and pol.policy.motif == "none"
    )  # the tokenizer does not see policy.motif
    assert tok.tokenizer == cfg.tokenizer and pol.predictor == cfg.predictor


def test_run_stage_trains_once_then_reuses(tmp_path):
    calls = []

    def train(folder, resume):
        calls.append(resume)
        (folder / "checkpoints" / "step_2").mkdir(parents=True)
        (folder / "metrics.csv").write_text(
            "step,name,value\n2,train/loss,1.0\n2,val/loss_flow,0.5\n"
        )
        return folder / "checkpoints" / "step_2"

    spec = StageSpec("policy", {"a": 1}, upstream="abc")
    first = run_stage(spec, tmp_path, train)
    assert not first.reused and calls == [False] and first.metrics == {"val/loss_flow": 0.5}
    assert (
        first.folder == tmp_path / "policy" / spec.hash
        and first.output == first.folder / "checkpoints" / "step_2"
    )
    again = run_stage(spec, tmp_path, train)
    assert (
        again.reused
        and calls == [False]
        and again.output == first.output
        and again.metrics == first.metrics
    )
    assert (
        run_stage(StageSpec("policy", {"a": 2}, upstream="abc"), tmp_path, train).folder
        != first.folder
    )


def test_interrupted_stage_resumes_from_its_checkpoints(tmp_path):
    calls = []

    def crash(folder, resume):
        calls.append(resume)
        (folder / "checkpoints").mkdir(parents=True, exist_ok=True)
        raise RuntimeError("killed")

    spec = StageSpec("tokenizer", {"a": 1})
    with pytest.raises(RuntimeError, match="killed"):
        run_stage(spec, tmp_path, crash)
    folder = spec.folder(tmp_path)
    assert (
        json.loads((folder / "stage.json").read_text())["complete"] is False
        and finished_output(folder) is None
    )

    def finish(folder, resume):
        calls.append(resume)
        return folder / "checkpoints"

    assert not run_stage(spec, tmp_path, finish).reused and calls == [False, True]


def test_a_second_run_waits_for_the_lock_then_finds_the_stage_finished(tmp_path):
    spec, order = StageSpec("predictor", {"a": 1}), []

    def slow(folder, resume):
        order.append("train")
        time.sleep(0.5)
        (folder / "out").mkdir()
        return folder / "out"

    results = []
    threads = [
        threading.Thread(target=lambda: results.append(run_stage(spec, tmp_path, slow)))
        for _ in range(2)
    ]
    for t in threads:
        t.start()
        time.sleep(0.1)
    for t in threads:
        t.join()
    assert order == ["train"] and sorted(r.reused for r in results) == [False, True]


def test_link_stage_points_the_run_dir_at_the_stage_folder(tmp_path):
    folder = tmp_path / "_stages" / "tokenizer" / "abc"
    folder.mkdir(parents=True)
    run = tmp_path / "sim" / "123"
    run.mkdir(parents=True)
    link_stage(run, "tokenizer", folder)
    assert (run / "tokenizer").is_symlink() and (run / "tokenizer").resolve() == folder.resolve()
    other = tmp_path / "_stages" / "tokenizer" / "def"
    other.mkdir()
    link_stage(run, "tokenizer", other)  # re-pointed atomically
    assert (run / "tokenizer").resolve() == other.resolve()
