import json
import sys
from pathlib import Path

import pytest
import torch

from motif_rl import keys
from motif_rl.checkpoint import CheckpointError
from motif_rl.config import load_recipe
from motif_rl.predictor.loss import MotifPredictorLoss
from motif_rl.predictor.metrics import evaluate_predictor
from motif_rl.predictor.modules import make_motif_inference
from motif_rl.predictor.pretrained import load_predictor
from motif_rl.train.predictor import train_predictor

sys.path.insert(0, str(Path(__file__).parents[1] / "encoders"))
from conftest import tiny_dinov2  # noqa: E402


def _sources(cfg, cameras=None):
    from motif_rl.data.sources import make_sources

    return make_sources(cfg.data, "predictor", cameras, progress=False)


def test_loaded_predictor_reproduces_the_held_out_metrics(stage2_env, tmp_path):
    cfg = load_recipe("cpu", stage2_env["overrides"] + ["predictor.train.max_steps=3"])
    pcfg = cfg.predictor
    final = train_predictor(
        cfg, pcfg, tmp_path, tokenizer_checkpoint=stage2_env["tokenizer"], progress=False
    )
    context, predictor, tokenizer, ck = load_predictor(final)
    assert not any(p.requires_grad for p in tokenizer.parameters())
    _, val = _sources(cfg)
    again = evaluate_predictor(
        MotifPredictorLoss(context, predictor, tokenizer),
        val,
        cfg.data.allocation,
        num_windows=48,
        batch_size=48,
        seed=cfg.seed + 5,
    )
    saved = json.loads((tmp_path / "eval.json").read_text())["metrics"]
    assert again.keys() == saved.keys()
    for group in saved:
        assert again[group] == pytest.approx(saved[group], rel=1e-5), group

    # the deployed TensorDict chain: observation -> z-hat -> nearest codebook entries
    batch = val.sample(5, torch.Generator().manual_seed(0))
    out = make_motif_inference(context, predictor, tokenizer)(batch.copy())
    z_hat, z_q, codes = out[keys.MOTIF_PRED], out[keys.MOTIF_Z_Q], out[keys.MOTIF_CODES]
    assert z_hat.shape == (5, 16, 8) and codes.shape == (5, 16) and codes.dtype == torch.int64
    book = tokenizer.quantizer.codebook.weight
    assert torch.equal(codes, torch.cdist(z_hat.reshape(-1, 8), book).argmin(-1).view(5, 16))
    torch.testing.assert_close(z_q, book[codes])


def test_dinov2_predictor_checks_the_vision_weights_on_load(stage2_env, tmp_path):
    cfg = load_recipe(
        "cpu",
        stage2_env["overrides"]
        + [
            "predictor.encoders.vision=dinov2",
            "predictor.encoders.image_size=28",
            "predictor.encoders.cameras=[rgb_base]",
            "predictor.train.max_steps=1",
        ],
    )
    pcfg = cfg.predictor
    model_dir = tmp_path / "dino"
    tiny_dinov2().save_pretrained(model_dir)
    final = train_predictor(
        cfg,
        pcfg,
        tmp_path / "run",
        tokenizer_checkpoint=stage2_env["tokenizer"],
        progress=False,
        context_kwargs={"vision_model": tiny_dinov2()},
    )
    context, predictor, tokenizer, _ = load_predictor(
        final, vision_weights=str(model_dir)
    )  # same weights, from disk
    batch = _sources(cfg, ["rgb_base"])[1].sample(3, torch.Generator().manual_seed(0))
    assert make_motif_inference(context, predictor, tokenizer)(batch)[keys.MOTIF_CODES].shape == (
        3,
        16,
    )
    other = tiny_dinov2()
    with torch.no_grad():
        other.embeddings.cls_token.add_(1.0)
    with pytest.raises(CheckpointError, match="not the ones"):
        load_predictor(final, vision_model=other)


def test_a_tokenizer_checkpoint_is_not_a_predictor(stage2_env):
    with pytest.raises(CheckpointError, match="not a predictor checkpoint"):
        load_predictor(stage2_env["tokenizer"])
