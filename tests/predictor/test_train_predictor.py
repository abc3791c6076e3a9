import json
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from motif_rl.checkpoint import CheckpointError, load_checkpoint
from motif_rl.config import load_recipe
from motif_rl.encoders.frozen import state_sha256
from motif_rl.tokenizer.pretrained import load_tokenizer
from motif_rl.train.predictor import FrozenModuleChangedError, check_frozen, train_predictor


def _cfg(env, *extra):
    cfg = load_recipe("cpu", env["overrides"] + list(extra))
    return cfg, cfg.predictor


def test_two_step_smoke_keeps_stage1_unchanged_and_writes_metrics(stage2_env, tmp_path):
    before = state_sha256(load_tokenizer(stage2_env["tokenizer"])[0])
    cfg, pcfg = _cfg(stage2_env, "predictor.train.max_steps=2")
    final = train_predictor(
        cfg, pcfg, tmp_path, tokenizer_checkpoint=stage2_env["tokenizer"], progress=False
    )
    assert (
        state_sha256(load_tokenizer(stage2_env["tokenizer"])[0]) == before
    )  # the Stage I checkpoint is untouched
    ck = load_checkpoint(final, with_train_state=True)
    assert ck.train_state["step"] == 2 and ck.manifest["stage"] == "predictor"
    assert (
        ck.manifest["tokenizer"]["params_sha256"] == before
    )  # and the copy trained against is the same weights
    tok_state = {
        k[len("tokenizer.") :]: v for k, v in ck.model_state.items() if k.startswith("tokenizer.")
    }
    assert state_sha256(tok_state) == before
    enc = ck.manifest["encoders"]["parts"]
    assert (
        enc["state"]["kind"] == "state"
        and enc["language"]["kind"] == "fixed"
        and "instructions_sha256" in enc["language"]
    )
    assert (
        ck.config["predictor"]["model"]["dim"] == 16
        and ck.config["tokenizer"]["model"]["latent_dim"] == 8
    )
    names = {line.split(",")[1] for line in (tmp_path / "metrics.csv").read_text().splitlines()[1:]}
    for name in (
        "train/loss_pred",
        "train/mse",
        "train/grad_norm",
        "val/all/loss_pred",
        "val/few/code_accuracy",
        "val/full/mse",
    ):
        assert name in names, name
    report = json.loads((tmp_path / "eval.json").read_text())
    assert report["held_out"] and report["metrics"]["all"]["windows"] == 48
    assert report["metrics"]["few"]["windows"] + report["metrics"]["full"]["windows"] == 48
    assert 0 <= report["metrics"]["few"]["code_accuracy"] <= 1
    with pytest.raises(FileExistsError, match="--resume"):
        train_predictor(
            cfg, pcfg, tmp_path, tokenizer_checkpoint=stage2_env["tokenizer"], progress=False
        )


def test_training_lowers_the_loss(stage2_env, tmp_path):
    cfg, pcfg = _cfg(
        stage2_env,
        "predictor.train.max_steps=40",
        "predictor.train.lr=3e-3",
        "predictor.train.warmup_ratio=0.0",
        "predictor.train.epochs=1",
    )
    train_predictor(
        cfg, pcfg, tmp_path, tokenizer_checkpoint=stage2_env["tokenizer"], progress=False
    )
    rows = [r.split(",") for r in (tmp_path / "metrics.csv").read_text().splitlines()[1:]]
    loss = [float(v) for s, n, v in rows if n == "train/loss_pred"]
    assert sum(loss[-5:]) / 5 < 0.7 * sum(loss[:5]) / 5


def test_resume_is_bit_exact(stage2_env, tmp_path):
    tok = stage2_env["tokenizer"]
    straight = _cfg(stage2_env, "predictor.train.max_steps=4", "predictor.train.checkpoint_every=2")
    a = train_predictor(*straight, tmp_path / "a", tokenizer_checkpoint=tok, progress=False)
    first = _cfg(stage2_env, "predictor.train.max_steps=2", "predictor.train.checkpoint_every=2")
    train_predictor(*first, tmp_path / "b", tokenizer_checkpoint=tok, progress=False)
    b = train_predictor(
        *straight, tmp_path / "b", tokenizer_checkpoint=tok, resume=True, progress=False
    )
    wa, wb = load_file(str(a / "model.safetensors")), load_file(str(b / "model.safetensors"))
    assert a.name == b.name == "step_00000004" and wa.keys() == wb.keys()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    other = _cfg(stage2_env, "predictor.train.max_steps=4", "predictor.model.depth=2")
    with pytest.raises(CheckpointError, match="predictor.model.depth"):
        train_predictor(
            *other, tmp_path / "b", tokenizer_checkpoint=tok, resume=True, progress=False
        )


def test_tokenizer_with_other_d_e_or_m_is_rejected(stage2_env, tmp_path):
    tok = stage2_env["tokenizer"]
    with pytest.raises(
        CheckpointError,
        match=r"d_e: 8 in the checkpoint, 64 in this recipe \(tokenizer.model.latent_dim\)",
    ):
        train_predictor(
            *_cfg(stage2_env, "tokenizer.model.latent_dim=64"),
            tmp_path / "x",
            tokenizer_checkpoint=tok,
            progress=False,
        )
    with pytest.raises(
        CheckpointError,
        match=r"M: 16 in the checkpoint, 8 in this recipe \(predictor.model.num_latents\)",
    ):
        train_predictor(
            *_cfg(stage2_env, "predictor.model.num_latents=8"),
            tmp_path / "y",
            tokenizer_checkpoint=tok,
            progress=False,
        )
    with pytest.raises(CheckpointError, match="no tokenizer checkpoint"):
        train_predictor(*_cfg(stage2_env), tmp_path / "z", tokenizer_checkpoint="", progress=False)


def test_vision_without_images_in_the_data_fails_clearly(stage2_env, tmp_path):
    from motif_rl.data.synthetic import write_synthetic_dataset

    plain = write_synthetic_dataset(
        tmp_path / "plain",
        tasks=["PushCube", "PickCube"],
        episodes_per_pair=6,
        min_steps=30,
        max_steps=40,
        seed=1,
    )
    cfg, pcfg = _cfg(
        stage2_env,
        f"data.dataset_dir={plain}",
        "predictor.encoders.vision=cnn",
        "predictor.encoders.image_size=16",
        "predictor.train.max_steps=1",
    )
    with pytest.raises(ValueError, match="(?s)needs camera images.*vision=none"):
        train_predictor(
            cfg,
            pcfg,
            tmp_path / "run",
            tokenizer_checkpoint=stage2_env["tokenizer"],
            progress=False,
        )


def test_cnn_vision_two_step_smoke_on_rgb_demos(stage2_env, tmp_path):
    cfg, pcfg = _cfg(
        stage2_env,
        "predictor.encoders.vision=cnn",
        "predictor.encoders.image_size=16",
        "predictor.encoders.cnn_channels=4",
        "predictor.encoders.state=false",
        "predictor.encoders.cameras=[rgb_base]",
        "predictor.train.max_steps=2",
    )
    final = train_predictor(
        cfg, pcfg, tmp_path, tokenizer_checkpoint=stage2_env["tokenizer"], progress=False
    )
    assert load_checkpoint(final).manifest["encoders"]["parts"]["vision"]["cameras"] == ["rgb_base"]


def test_dinov2_two_step_smoke_and_frozen_backbone(stage2_env, tmp_path):
    sys.path.insert(0, str(Path(__file__).parents[1] / "encoders"))
    from conftest import tiny_dinov2

    model = tiny_dinov2()
    before = state_sha256(model)
    cfg, pcfg = _cfg(
        stage2_env,
        "predictor.encoders.vision=dinov2",
        "predictor.encoders.image_size=28",
        "predictor.encoders.cameras=[rgb_base]",
        "predictor.train.max_steps=2",
    )
    final = train_predictor(
        cfg,
        pcfg,
        tmp_path,
        tokenizer_checkpoint=stage2_env["tokenizer"],
        progress=False,
        context_kwargs={"vision_model": model},
    )
    assert state_sha256(model) == before
    ck = load_checkpoint(final)
    assert (
        ck.manifest["encoders"]["parts"]["vision"]["params_sha256"]
        == before
        == ck.manifest["frozen_sha256"]["context.vision.backbone"]
    )
    assert not any(
        "backbone" in k for k in ck.model_state
    )  # the frozen backbone is referenced, not copied


def test_check_frozen_notices_a_changed_tokenizer(stage2_env):
    from motif_rl.encoders import build_context_encoder
    from motif_rl.train.predictor import frozen_fingerprints

    tok = load_tokenizer(stage2_env["tokenizer"])[0]
    ctx = build_context_encoder(_cfg(stage2_env)[1].encoders)
    fp = frozen_fingerprints(tok, ctx)
    check_frozen(fp, tok, ctx)
    with torch.no_grad():
        next(tok.parameters()).add_(1e-3)
    with pytest.raises(FrozenModuleChangedError, match="tokenizer"):
        check_frozen(fp, tok, ctx)
