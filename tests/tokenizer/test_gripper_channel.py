"""The tokenizer with tokenizer.model.gripper_channel: 10 values per step, trains, reconstructs,
is recorded in its checkpoint, and refuses windows cut the other way naming the key."""

import pytest
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.checkpoint import CheckpointError
from motif_rl.config import ConfigError, TokenizerLossConfig, load_recipe
from motif_rl.tokenizer.loss import MotifTokenizerLoss
from motif_rl.tokenizer.model import MotifTokenizer
from tests.policy.tiny_stages import TOKENIZER, tiny_stage_data

from .conftest import tiny_model_config, window_batch


def gripper_batch(B=6, seed=0) -> TensorDict:
    """:func:`window_batch` with a 10th value per step: open (+1) then closed (-1) from a
    per-window step."""
    b = window_batch(B=B, D=10, seed=seed)
    close_at = torch.arange(B)[:, None] * 5 + 2
    b[keys.POSE_WINDOW][..., 9] = torch.where(torch.arange(32) < close_at, 1.0, -1.0)
    return b


def test_config_switch_sets_the_step_width_and_is_validated():
    assert tiny_model_config().step_dim == 9
    assert tiny_model_config(gripper_channel=True).step_dim == 10
    with pytest.raises(ValueError, match="tokenizer.model.gripper_channel must be true or false"):
        tiny_model_config(gripper_channel="yes")
    cfg = load_recipe("cpu", ["tokenizer.model.gripper_channel=true"])
    assert cfg.tokenizer.model.gripper_channel is True and cfg.tokenizer.model.pose_dim == 9
    with pytest.raises(ConfigError, match="gripper_channel"):
        load_recipe("cpu", ["tokenizer.model.gripper_channel=3"])


def test_a_tiny_tokenizer_learns_to_reconstruct_ten_values_per_step():
    torch.manual_seed(0)
    cfg = tiny_model_config(gripper_channel=True, reinit_every=0)
    model = MotifTokenizer(cfg, 32)
    assert model.pose_mean.shape == (10,) and model.encoder.input_proj.in_features == 10
    batch = gripper_batch()
    x, mask = batch[keys.POSE_WINDOW], batch[keys.WINDOW_MASK]
    model.set_normalization(x[mask].mean(0), x[mask].std(0))
    loss = MotifTokenizerLoss(model, None, TokenizerLossConfig(use_nce=False, use_adv=False))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)

    def gripper_error():
        with torch.no_grad():
            recon = model(x, batch[keys.WINDOW_PROGRESS], mask)[3]
        assert recon.shape == (6, 32, 10)
        return float((recon[..., 9] - x[..., 9])[mask].pow(2).mean())

    before = gripper_error()
    for _ in range(150):
        out = loss(batch)
        opt.zero_grad()
        (out["loss_recon"] + out["loss_codebook"] + out["loss_commitment"]).backward()
        opt.step()
    assert gripper_error() < 0.25 * before  # 1.1 -> 0.07 here


def test_windows_cut_the_other_way_name_the_key():
    with_channel = MotifTokenizer(tiny_model_config(gripper_channel=True), 32)
    without = MotifTokenizer(tiny_model_config(), 32)
    nine, ten = window_batch(), gripper_batch()
    p = nine[keys.WINDOW_PROGRESS]
    with pytest.raises(ValueError, match=r"9 values per step.*gripper_channel=true"):
        with_channel(nine[keys.POSE_WINDOW], p)
    with pytest.raises(ValueError, match=r"10 values per step.*gripper_channel=false"):
        without(ten[keys.POSE_WINDOW], p)
    assert with_channel(ten[keys.POSE_WINDOW], p)[3].shape == (6, 32, 10)


def test_trained_checkpoint_records_the_channel_and_stage_two_checks_it(tmp_path):
    from motif_rl.tokenizer.analysis import analyze_tokenizer
    from motif_rl.tokenizer.pretrained import load_tokenizer
    from motif_rl.train.predictor import load_frozen_tokenizer
    from motif_rl.train.tokenizer import train_tokenizer

    torch.set_num_threads(1)
    with tiny_stage_data(tmp_path) as data:
        cfg = load_recipe("cpu", data + TOKENIZER + ["tokenizer.model.gripper_channel=true"])
        ckpt = train_tokenizer(cfg, tmp_path / "tok", progress=False)
        tok, _, ck = load_tokenizer(ckpt, expected=cfg.tokenizer.model, window_size=32)
        assert ck.config["tokenizer"]["model"]["gripper_channel"] is True
        assert tok.cfg.step_dim == 10 and tok.pose_std.shape == (10,)
        # `motif-rl analyze tokenizer`: windows cut as the checkpoint says, metrics per value
        report = analyze_tokenizer(ckpt, tmp_path / "ana", num_windows=64)
        assert len(report["reconstruction"]["mse_per_dim"]) == 10
        plain = load_recipe("cpu", data + TOKENIZER)
        with pytest.raises(
            CheckpointError, match=r"tokenizer.model.gripper_channel: True in checkpoint, False"
        ):
            load_tokenizer(ckpt, expected=plain.tokenizer.model)
        with pytest.raises(CheckpointError, match=r"tokenizer.model.gripper_channel\)"):
            load_frozen_tokenizer(ckpt, plain, plain.predictor)
