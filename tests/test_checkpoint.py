import json
import pickle

import pytest
import torch

from motif_rl.checkpoint import (
    CheckpointError,
    CheckpointManager,
    check_config_matches,
    flatten_state,
    load_checkpoint,
    load_state_checked,
    resolve_checkpoint,
    save_checkpoint,
    unflatten_state,
)


def _save(path, **kw):
    args = dict(
        config={"a": 1, "nested": {"b": [1, 2]}},
        model_state={"net.w": torch.randn(3, 2)},
        normalization={"pose_mean": torch.zeros(9)},
        manifest={"seed": 0},
    )
    args.update(kw)
    return save_checkpoint(path, **args)


def test_state_flattening_round_trip():
    opt = torch.optim.AdamW([torch.nn.Parameter(torch.randn(3))], lr=1e-3)
    opt.param_groups[0]["params"][0].grad = torch.ones(3)
    opt.step()
    state = {
        "optimizer": opt.state_dict(),
        "tuple": (1, 2.5, None),
        "rng": torch.get_rng_state(),
        "ints": {3: "x"},
    }
    tensors = {}
    tree = flatten_state(state, tensors)
    back = unflatten_state(json.loads(json.dumps(tree)), tensors)
    assert back["tuple"] == (1, 2.5, None) and back["ints"] == {3: "x"}
    assert torch.equal(back["rng"], state["rng"])
    assert torch.equal(
        back["optimizer"]["state"][0]["exp_avg"], state["optimizer"]["state"][0]["exp_avg"]
    )
    with pytest.raises(TypeError, match="without pickle"):
        flatten_state({"f": object()}, {})


def test_save_load_and_no_pickle(tmp_path, monkeypatch):
    w = torch.randn(3, 2)
    path = _save(
        tmp_path / "ck", model_state={"net.w": w}, train_state={"step": 5, "x": torch.arange(3)}
    )
    assert sorted(p.name for p in path.iterdir()) == [
        "config.json",
        "manifest.json",
        "model.safetensors",
        "normalization.safetensors",
        "train_state.json",
        "train_state.safetensors",
    ]

    def boom(*a, **k):
        raise AssertionError("pickle used")

    monkeypatch.setattr(pickle, "load", boom)
    monkeypatch.setattr(pickle, "loads", boom)
    monkeypatch.setattr(torch, "load", boom)
    ck = load_checkpoint(path, with_train_state=True)
    assert torch.equal(ck.model_state["net.w"], w) and ck.config["nested"]["b"] == [1, 2]
    assert ck.train_state["step"] == 5 and torch.equal(ck.train_state["x"], torch.arange(3))
    assert torch.equal(ck.submodule_state("net")["w"], w)


def test_atomic_replace_leaves_no_temp_dirs(tmp_path):
    _save(tmp_path / "ck", manifest={"v": 1})
    _save(tmp_path / "ck", manifest={"v": 2})
    assert load_checkpoint(tmp_path / "ck").manifest["v"] == 2
    assert [p.name for p in tmp_path.iterdir()] == ["ck"]


def test_failed_write_keeps_the_old_checkpoint(tmp_path):
    _save(tmp_path / "ck", manifest={"v": 1})
    with pytest.raises(TypeError):
        _save(tmp_path / "ck", manifest={"v": 2}, train_state={"bad": object()})
    assert load_checkpoint(tmp_path / "ck").manifest["v"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["ck"]


def test_errors_for_missing_and_incomplete(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nope")
    path = _save(tmp_path / "ck")
    (path / "manifest.json").unlink()
    with pytest.raises(CheckpointError, match="missing manifest.json"):
        load_checkpoint(path)
    _save(tmp_path / "ck2")
    with pytest.raises(CheckpointError, match="cannot be resumed"):
        load_checkpoint(tmp_path / "ck2", with_train_state=True)


def test_manager_latest_and_pruning(tmp_path):
    mgr = CheckpointManager(tmp_path, keep=2)
    assert mgr.latest() is None
    for step in (10, 20, 30):
        mgr.save(
            step,
            config={},
            model_state={"w": torch.zeros(1)},
            normalization={},
            manifest={"step": step},
        )
    assert mgr.latest().name == "step_00000030"
    assert sorted(p.name for p in (tmp_path / "checkpoints").glob("step_*")) == [
        "step_00000020",
        "step_00000030",
    ]
    assert resolve_checkpoint(tmp_path) == mgr.latest()


def test_config_mismatch_and_weight_mismatch_messages(tmp_path):
    with pytest.raises(
        CheckpointError, match=r"tokenizer.model.d_model: 64 in checkpoint, 256 here"
    ):
        check_config_matches(
            {"d_model": 64, "k": [5, 3]}, {"d_model": 256, "k": [5, 3]}, "tokenizer.model", tmp_path
        )
    check_config_matches({"k": [5, 3]}, {"k": (5, 3)}, "x")  # lists and tuples compare equal
    net = torch.nn.Linear(2, 3)
    with pytest.raises(CheckpointError, match=r"weight: \(3, 4\) in checkpoint, \(3, 2\) here"):
        load_state_checked(net, {"weight": torch.zeros(3, 4), "bias": torch.zeros(3)}, "net")
    with pytest.raises(CheckpointError, match="missing: bias"):
        load_state_checked(net, {"weight": torch.zeros(3, 2)}, "net")
