"""Tiny random DINOv2 / T5 models saved in the ``save_pretrained`` layout (no download)."""

import pytest
import torch


def tiny_dinov2():
    from transformers import Dinov2Config, Dinov2Model

    torch.manual_seed(0)
    return Dinov2Model(
        Dinov2Config(
            hidden_size=16,
            num_hidden_layers=1,
            num_attention_heads=2,
            intermediate_size=32,
            image_size=28,
            patch_size=14,
        )
    ).eval()


def tiny_t5():
    from transformers import ByT5Tokenizer, T5Config, T5EncoderModel

    torch.manual_seed(0)
    cfg = T5Config(
        vocab_size=384,
        d_model=16,
        d_kv=8,
        d_ff=32,
        num_layers=1,
        num_heads=2,
        decoder_start_token_id=0,
    )
    return T5EncoderModel(cfg).eval(), ByT5Tokenizer()


@pytest.fixture(scope="session")
def dinov2_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("dinov2-tiny")
    tiny_dinov2().save_pretrained(path)
    return path


@pytest.fixture(scope="session")
def t5_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("t5-tiny")
    model, tok = tiny_t5()
    model.save_pretrained(path)
    tok.save_pretrained(path)
    return path
