"""A tiny real policy checkpoint (Stage I -> II -> III, 2 steps each, synthetic data) to serve."""

import pytest
import torch

from tests.policy.tiny_stages import POLICY, PREDICTOR, TOKENIZER, tiny_stage_data


@pytest.fixture(scope="session")
def policy_ckpt(tmp_path_factory):
    """The final Stage III checkpoint; its manifest names the Stage II checkpoint it needs."""
    from motif_rl.config import load_recipe
    from motif_rl.policy.conditioning import load_conditioning
    from motif_rl.train.policy import train_policy
    from motif_rl.train.predictor import train_predictor
    from motif_rl.train.tokenizer import train_tokenizer

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("serve-ckpt")
    with tiny_stage_data(root) as data:
        tok = train_tokenizer(load_recipe("cpu", data + TOKENIZER), root / "tok", progress=False)
        cfg = load_recipe("cpu", data + TOKENIZER + PREDICTOR)
        pred = train_predictor(
            cfg, cfg.predictor, root / "pred", tokenizer_checkpoint=tok, progress=False
        )
        cfg = load_recipe("cpu", data + TOKENIZER + POLICY)
        yield train_policy(
            cfg, cfg.policy, load_conditioning(pred), root / "policy", progress=False
        )
