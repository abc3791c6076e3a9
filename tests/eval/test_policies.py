"""The actor registry: one loader function per checkpoint stage, imported like any function."""

import json

import pytest

from motif_rl.checkpoint import MODEL_FILE
from motif_rl.eval.policies import ACTOR_LOADERS, PolicyError, load_policy


def test_every_stage_that_can_act_has_a_loader_function():
    from motif_rl.eval.policies import load_dp_actor_checked
    from motif_rl.policy.actor import load_actor
    from motif_rl.policy.oracle import load_oracle_actor

    assert list(ACTOR_LOADERS) == ["policy", "diffusion_policy", "residual", "gt_motif_oracle"]
    assert ACTOR_LOADERS["policy"] is load_actor
    assert ACTOR_LOADERS["diffusion_policy"] is load_dp_actor_checked  # + robot-table check
    assert ACTOR_LOADERS["gt_motif_oracle"] is load_oracle_actor
    assert all(callable(loader) for loader in ACTOR_LOADERS.values())


def test_a_stage_without_a_loader_cannot_act(tmp_path):
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / MODEL_FILE).write_bytes(b"")
    (ckpt / "manifest.json").write_text(json.dumps({"stage": "tokenizer"}))
    with pytest.raises(PolicyError, match=r"stage 'tokenizer' cannot act; evaluate a policy"):
        load_policy(str(ckpt), "panda", None)


def _dp_checkpoint(tmp_path, table):
    import torch

    from motif_rl.checkpoint import save_checkpoint

    return save_checkpoint(
        tmp_path / "dp",
        config={},
        model_state={"w": torch.zeros(1)},
        normalization={"x": torch.zeros(1)},
        manifest={"stage": "diffusion_policy", "robot_table": table},
    )


def test_dp_loader_needs_only_the_robots_id_to_agree(tmp_path, monkeypatch):
    import dataclasses

    import pytest

    from motif_rl.checkpoint import CheckpointError
    from motif_rl.embodiment import get_embodiment, registry
    from motif_rl.eval import policies

    monkeypatch.setattr(policies, "load_dp_actor", lambda ckpt, robot: ("loaded", robot))
    # a robot of the checkpoint that this process does not know: refused, naming it
    extra = _dp_checkpoint(tmp_path / "a", ["panda", "xarm6", "widowxai", "gone_robot"])
    with pytest.raises(CheckpointError, match="gone_robot"):
        policies.load_dp_actor_checked(extra, "panda")
    same_ids = _dp_checkpoint(tmp_path / "b", ["panda", "xarm6", "widowxai"])
    assert policies.load_dp_actor_checked(same_ids, "xarm6") == ("loaded", "xarm6")
    # a robot registered here after training (the conftest fixture unregisters it) does not matter
    name = "late_robot"
    registry._REGISTRY[name] = dataclasses.replace(get_embodiment("panda"), name=name)
    assert policies.load_dp_actor_checked(same_ids, "xarm6") == ("loaded", "xarm6")
    swapped = _dp_checkpoint(tmp_path / "c", ["xarm6", "panda", "widowxai"])
    with pytest.raises(CheckpointError, match="one-hot would mix robots"):
        policies.load_dp_actor_checked(swapped, "panda")
