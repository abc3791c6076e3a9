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
