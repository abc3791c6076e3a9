"""``policy.ema``: an EMA of the Stage III weights kept after every optimiser step, saved as
``policy_ema.*``, continued bit-exactly by a resume, validated as ``val/ema_*``, and picked at
rollout time by ``policy.actor.weights`` (auto | raw | ema); off by default (the released code)."""

import pytest
import torch
from safetensors.torch import load_file, save_file

from motif_rl.checkpoint import MODEL_FILE, CheckpointError, load_checkpoint
from motif_rl.config import load_recipe
from motif_rl.config.overrides import ConfigError, apply_overrides
from motif_rl.config.policy import ActorConfig, PolicyStageConfig
from motif_rl.eval.policies import resolve_test_time
from motif_rl.policy.actor import load_actor
from motif_rl.policy.rollout_settings import parse_rollout_settings, with_rollout_settings
from motif_rl.recipes.stages import TEST_TIME_KEYS
from motif_rl.train.policy import train_policy

from .conftest import flow_sampler, tiny_conditioning
from .test_train import TINY

# dropout draws from the training RNG: an EMA that consumed it would change the raw weights
STEPS = ["policy.train.checkpoint_every=2", "policy.train.val_every=1", "policy.model.dropout=0.1"]


def _train(out, *words, resume=False, sources=None):
    cfg = load_recipe("cpu", TINY + STEPS + list(words))
    return train_policy(
        cfg, cfg.policy, tiny_conditioning(), out, resume=resume, sources=sources, progress=False
    )


def _weights(ckpt_dir) -> dict[str, torch.Tensor]:
    return load_file(str(ckpt_dir / MODEL_FILE))


def _strip_ema(ckpt_dir) -> dict[str, torch.Tensor]:
    """Rewrite a checkpoint's weights without its ``policy_ema.*``; returns the full weights."""
    state = _weights(ckpt_dir)
    kept = {k: v for k, v in state.items() if not k.startswith("policy_ema.")}
    save_file(kept, ckpt_dir / MODEL_FILE)
    return state


def _metric_names(run_dir) -> set[str]:
    return {line.split(",")[1] for line in (run_dir / "metrics.csv").read_text().splitlines()[1:]}


def _sub(state: dict, prefix: str) -> dict[str, torch.Tensor]:
    return {k[len(prefix) + 1 :]: v for k, v in state.items() if k.startswith(prefix + ".")}


@pytest.fixture(scope="module")
def runs(tmp_path_factory, synthetic_sources):
    """4 steps with ema on, 2 + a resumed 2 with ema on, and 4 with ema off (same seed)."""
    root = tmp_path_factory.mktemp("ema")
    ema = ["policy.ema=true", "policy.train.max_steps=4"]
    straight = _train(root / "ema", *ema, sources=synthetic_sources)
    _train(
        root / "resumed", "policy.ema=true", "policy.train.max_steps=2", sources=synthetic_sources
    )
    resumed = _train(root / "resumed", *ema, resume=True, sources=synthetic_sources)
    off = _train(root / "off", "policy.train.max_steps=4", sources=synthetic_sources)
    return {"ema": straight, "resumed": resumed, "off": off, "root": root}


def test_ema_is_saved_differs_from_the_raw_weights_and_is_validated(runs):
    state = _weights(runs["ema"])
    raw, avg = _sub(state, "policy"), _sub(state, "policy_ema.averaged")
    assert raw.keys() == avg.keys() and raw
    assert int(state["policy_ema.num_updates"]) == 4  # one update per optimiser step
    trained = [k for k in raw if k.startswith("dit.") and raw[k].is_floating_point()]
    assert any(not torch.equal(raw[k], avg[k]) for k in trained)  # averaged, not copied
    assert {"val/loss_flow", "val/ema_loss_flow"} <= _metric_names(runs["root"] / "ema")


def test_resume_continues_the_same_average_bit_exactly(runs):
    a, b = _weights(runs["ema"]), _weights(runs["resumed"])
    assert runs["ema"].name == runs["resumed"].name == "step_00000004" and a.keys() == b.keys()
    assert any(k.startswith("policy_ema.") for k in a)
    assert all(torch.equal(a[k], b[k]) for k in a), [k for k in a if not torch.equal(a[k], b[k])]


def test_ema_off_saves_none_and_the_ema_leaves_the_raw_trajectory_alone(runs):
    off, on = _weights(runs["off"]), _weights(runs["ema"])
    assert not any(k.startswith("policy_ema") for k in off)
    assert {f"policy.{k}" for k in _sub(on, "policy")} == set(off)
    assert all(torch.equal(off[k], on[k]) for k in off)  # same raw weights, step for step
    assert "val/ema_loss_flow" not in _metric_names(runs["root"] / "off")


def test_resume_refuses_a_checkpoint_without_the_ema(runs, synthetic_sources, tmp_path):
    # a run trained without it, resumed with policy.ema=true: the config check names the key
    with pytest.raises(CheckpointError, match=r"policy\.ema: False in checkpoint, True here"):
        _train(
            runs["root"] / "off",
            "policy.ema=true",
            "policy.train.max_steps=4",
            resume=True,
            sources=synthetic_sources,
        )
    # a checkpoint of an ema run whose policy_ema.* weights are gone
    out = tmp_path / "stripped"
    _train(out, "policy.ema=true", "policy.train.max_steps=2", sources=synthetic_sources)
    ckpt = out / "checkpoints" / "step_00000002"
    _strip_ema(ckpt)
    with pytest.raises(CheckpointError, match=r"holds no EMA of the weights \(policy_ema\.\*\)"):
        _train(
            out,
            "policy.ema=true",
            "policy.train.max_steps=4",
            resume=True,
            sources=synthetic_sources,
        )


def _acting(ckpt, **kw) -> dict[str, torch.Tensor]:
    actor = load_actor(ckpt, "panda", conditioning=tiny_conditioning(), **kw)
    return flow_sampler(actor).policy.state_dict()


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_actor_weights_pick_the_ema_or_the_raw_tensors(runs):
    state = load_checkpoint(runs["ema"]).model_state
    raw, avg = _sub(state, "policy"), _sub(state, "policy_ema.averaged")
    assert not _same(raw, avg)
    assert _same(_acting(runs["ema"]), avg)  # auto: trained with policy.ema -> the EMA
    assert _same(_acting(runs["ema"], weights="auto"), avg)
    assert _same(_acting(runs["ema"], weights="ema"), avg)
    assert _same(_acting(runs["ema"], weights="raw"), raw)
    off = _sub(load_checkpoint(runs["off"]).model_state, "policy")
    assert _same(_acting(runs["off"]), off) and _same(_acting(runs["off"], weights="raw"), off)


def test_ema_weights_on_a_checkpoint_without_them_name_the_fix(runs, tmp_path):
    fix = r"retrain with policy\.ema=true, or use policy\.actor\.weights=raw"
    with pytest.raises(ConfigError, match=r"policy\.actor\.weights=ema .*" + fix):
        load_actor(runs["off"], "panda", conditioning=tiny_conditioning(), weights="ema")
    # refused by motif-rl eval from the checkpoint's config, before any rollout
    with pytest.raises(ConfigError, match=fix):
        resolve_test_time(str(runs["off"]), ["policy.actor.weights=ema"])
    assert resolve_test_time(str(runs["off"]), ["policy.actor.weights=raw"]) == {
        "policy.actor.weights": "raw"
    }
    assert resolve_test_time(str(runs["ema"]), ["policy.actor.weights=ema"]) == {
        "policy.actor.weights": "ema"
    }
    with pytest.raises(ConfigError, match=r"policy\.actor\.weights must be one of"):
        load_actor(runs["ema"], "panda", conditioning=tiny_conditioning(), weights="best")


def test_an_ema_checkpoint_missing_its_ema_weights_is_refused_unless_raw(runs, tmp_path):
    import shutil

    ckpt = tmp_path / "ckpt"
    shutil.copytree(runs["ema"], ckpt)
    state = _strip_ema(ckpt)
    with pytest.raises(CheckpointError, match=r"holds no EMA weights .*policy\.actor\.weights=raw"):
        _acting(ckpt)
    assert _same(_acting(ckpt, weights="raw"), _sub(state, "policy"))


def test_the_oracle_loader_takes_the_weights_setting(tmp_path, synthetic_sources):
    from motif_rl.policy.oracle import load_oracle_actor, write_oracle_checkpoint

    gt = _train(
        tmp_path / "gt",
        "policy.motif=ground_truth",
        "policy.train.max_steps=1",
        sources=synthetic_sources,
    )
    oracle = write_oracle_checkpoint(gt, tmp_path / "oracle")
    with pytest.raises(ConfigError, match=r"policy\.actor\.weights=ema"):
        load_oracle_actor(oracle, "panda", weights="ema")


def test_config_defaults_and_validation():
    pcfg = PolicyStageConfig()
    assert (pcfg.ema, pcfg.ema_power, pcfg.ema_max_decay, pcfg.actor.weights) == (
        False,
        0.75,
        0.9999,
        "auto",
    )
    assert load_recipe("cpu").policy.ema is False and load_recipe("paper").policy.ema is False
    on = apply_overrides(PolicyStageConfig(), ["ema=true", "actor.weights=ema"])
    assert on.ema and on.actor.weights == "ema"
    for kw, match in (
        ({"ema_power": 0.0}, "ema_power must be > 0"),
        ({"ema_max_decay": 1.0}, r"ema_max_decay in \[0, 1\)"),
        ({"ema_max_decay": -0.1}, r"ema_max_decay in \[0, 1\)"),
        ({"actor": ActorConfig(weights="ema")}, r"weights=ema .*policy\.ema is false"),
    ):
        with pytest.raises(ValueError, match=match):
            PolicyStageConfig(**kw)
    with pytest.raises(ValueError, match=r"weights must be one of \('auto', 'ema', 'raw'\)"):
        ActorConfig(weights="both")
    with pytest.raises(ConfigError, match="policy.ema_power"):
        load_recipe("cpu", ["policy.ema_power=-1"])


def test_weights_is_a_test_time_setting_and_ema_a_training_one():
    assert parse_rollout_settings(["policy.actor.weights=raw"]) == {"policy.actor.weights": "raw"}
    with pytest.raises(ConfigError, match=r"policy\.actor\.weights must be one of"):
        with_rollout_settings(PolicyStageConfig(), 16, weights="both")
    with pytest.raises(ConfigError, match="policy.ema is not a test-time setting"):
        parse_rollout_settings(["policy.ema=true"])
    out = with_rollout_settings(PolicyStageConfig(ema=True), 16, weights="ema")
    assert out.actor.weights == "ema" and out.ema
    assert "policy.actor.weights" in TEST_TIME_KEYS and "policy.ema" not in TEST_TIME_KEYS
