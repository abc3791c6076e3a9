"""``motif-rl eval --obs``: refused before any rollout when it is not what the policy reads."""

import json

import pytest

from motif_rl.checkpoint import MODEL_FILE
from motif_rl.eval.policies import PolicyError, check_observation, trained_observation


def _ckpt(path, manifest):
    path.mkdir(parents=True)
    (path / MODEL_FILE).write_bytes(b"")
    (path / "manifest.json").write_text(json.dumps(manifest))
    return path


def _predictor(tmp_path, name, vision: dict | None):
    parts = {"state": {"kind": "state"}, **({"vision": vision} if vision else {})}
    return _ckpt(tmp_path / name, {"stage": "predictor", "encoders": {"parts": parts}})


def _policy(tmp_path, name, predictor, stage="policy"):
    return _ckpt(
        tmp_path / name,
        {"stage": stage, "conditioning": {"predictor_checkpoint": str(predictor)}},
    )


@pytest.fixture
def ckpts(tmp_path):
    rgb_pred = _predictor(
        tmp_path, "pred-rgb", {"kind": "cnn", "cameras": ["rgb_base", "rgb_wrist"]}
    )
    state_pred = _predictor(tmp_path, "pred-state", None)
    rgb = _policy(tmp_path, "policy-rgb", rgb_pred)
    return {
        "rgb": rgb,
        "state": _policy(tmp_path, "policy-state", state_pred),
        "oracle": _policy(tmp_path, "oracle-rgb", rgb_pred, stage="gt_motif_oracle"),
        "dp": _ckpt(tmp_path / "dp", {"stage": "diffusion_policy"}),
        "residual": _ckpt(tmp_path / "res", {"stage": "residual", "base_policy": str(rgb)}),
        "orphan": _policy(tmp_path, "policy-orphan", tmp_path / "gone"),
    }


def test_trained_observation_from_the_manifests(ckpts):
    assert trained_observation(str(ckpts["rgb"]))[0] == "rgb"
    assert (
        "encodes rgb_base, rgb_wrist with vision=cnn" in trained_observation(str(ckpts["rgb"]))[1]
    )
    assert trained_observation(str(ckpts["state"]))[0] == "state"
    assert trained_observation(str(ckpts["oracle"]))[0] == "rgb"
    assert trained_observation(str(ckpts["dp"]))[0] == "state"
    obs, why = trained_observation(str(ckpts["residual"]))
    assert obs == "rgb" and why.startswith(f"its base policy {ckpts['rgb']}")
    # nothing to go by: no refusal (the actor loader reports the missing predictor)
    assert trained_observation(str(ckpts["orphan"])) is None
    assert trained_observation("hold") is None and trained_observation("random") is None


def test_an_rgb_policy_with_state_obs_says_to_add_obs_rgb(ckpts):
    spec = str(ckpts["rgb"])
    with pytest.raises(PolicyError, match=rf"reads camera images .*--policy {spec} --obs rgb"):
        check_observation(spec, "state")
    check_observation(spec, "rgb")  # what it was trained on: accepted


def test_a_state_policy_with_rgb_obs_says_to_drop_it(ckpts):
    with pytest.raises(PolicyError, match="trained on state observations .*drop --obs rgb"):
        check_observation(str(ckpts["state"]), "rgb")
    with pytest.raises(PolicyError, match="Diffusion Policy baseline reads state"):
        check_observation(str(ckpts["dp"]), "rgb")
    check_observation(str(ckpts["state"]), "state")
    for builtin in ("hold", "random"):
        check_observation(builtin, "rgb")  # no training observations to contradict


def test_cli_refuses_before_any_rollout(ckpts, tmp_path, capsys):
    from motif_rl.cli import main

    out = tmp_path / "eval"
    code = main(
        ["eval", "--policy", str(ckpts["rgb"]), "--pairs", "panda:PushCube"] + ["--out", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 1 and "--obs rgb" in err and "reads camera images" in err
    assert not out.exists()  # refused before the output dir was claimed
