import pytest
import torch

from motif_rl.checkpoint import CheckpointError, save_checkpoint
from motif_rl.config import load_recipe, to_dict
from motif_rl.tokenizer.model import MotifTokenizer
from motif_rl.tokenizer.pretrained import load_tokenizer


def _save_cpu_tokenizer(path):
    cfg = load_recipe("cpu")
    model = MotifTokenizer(cfg.tokenizer.model, cfg.data.window_size)
    save_checkpoint(
        path,
        config=to_dict(cfg),
        model_state={f"tokenizer.{k}": v for k, v in model.state_dict().items()},
        normalization={},
        manifest={"stage": "tokenizer"},
    )
    return cfg, model


def test_load_rebuilds_the_same_model(tmp_path):
    cfg, model = _save_cpu_tokenizer(tmp_path / "ck")
    loaded, _, _ = load_tokenizer(tmp_path / "ck", expected=cfg.tokenizer.model, window_size=32)
    x, p = torch.randn(2, 32, 9), torch.rand(2, 32)
    assert torch.equal(loaded.encode(x, p), model.eval().encode(x, p))


def test_checkpoint_from_another_preset_is_rejected(tmp_path):
    _save_cpu_tokenizer(tmp_path / "ck")
    paper = load_recipe("paper")
    with pytest.raises(
        CheckpointError, match=r"tokenizer.model.d_model: 64 in checkpoint, 256 here"
    ):
        load_tokenizer(tmp_path / "ck", expected=paper.tokenizer.model)
    with pytest.raises(CheckpointError, match="windows of 32 steps"):
        load_tokenizer(tmp_path / "ck", window_size=16)


def test_wrong_stage_or_weights(tmp_path):
    save_checkpoint(
        tmp_path / "p",
        config={"predictor": {}},
        model_state={"w": torch.zeros(1)},
        normalization={},
        manifest={"stage": "predictor"},
    )
    with pytest.raises(CheckpointError, match="not a tokenizer checkpoint"):
        load_tokenizer(tmp_path / "p")
    cfg = load_recipe("cpu")
    save_checkpoint(
        tmp_path / "w",
        config=to_dict(cfg),
        model_state={"tokenizer.encoder.input_proj.weight": torch.zeros(64, 8)},
        normalization={},
        manifest={"stage": "tokenizer"},
    )
    with pytest.raises(CheckpointError, match="do not fit"):
        load_tokenizer(tmp_path / "w")
