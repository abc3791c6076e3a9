"""The shot count an evaluation records for reports comes from the policy's manifest."""

import json

from motif_rl.checkpoint import MODEL_FILE
from motif_rl.eval.policies import policy_metadata


def _checkpoint(tmp_path, manifest):
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / MODEL_FILE).write_bytes(b"")
    (ckpt / "manifest.json").write_text(json.dumps(manifest))
    return str(ckpt)


def test_shots_come_from_the_training_split(tmp_path):
    assert policy_metadata(_checkpoint(tmp_path, {"stage": "policy", "dataset": {"shots": 5}})) == {
        "shots": 5
    }


def test_no_shots_for_builtin_policies_or_manifests_without_a_split(tmp_path):
    assert policy_metadata("random") == {}
    assert policy_metadata(_checkpoint(tmp_path, {"stage": "policy"})) == {}
