"""A tiny real policy checkpoint (Stage I -> II -> III, 2 steps each, synthetic data) to serve."""

import os

import pytest
import torch

from tests.policy.test_pipeline import ALLOC, POLICY, PREDICTOR, TOKENIZER


@pytest.fixture(scope="session")
def policy_ckpt(tmp_path_factory):
    """The final Stage III checkpoint; its manifest names the Stage II checkpoint it needs."""
    from motif_rl.config import load_recipe
    from motif_rl.data.synthetic import write_synthetic_dataset
    from motif_rl.policy.conditioning import load_conditioning
    from motif_rl.train.policy import train_policy
    from motif_rl.train.predictor import train_predictor
    from motif_rl.train.tokenizer import train_tokenizer

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("serve-ckpt")
    saved = {k: os.environ.get(k) for k in ("MOTIF_DATA_CACHE", "MOTIF_HOME")}
    os.environ["MOTIF_DATA_CACHE"], os.environ["MOTIF_HOME"] = (
        str(root / "cache"),
        str(root / "home"),
    )
    try:
        syn = write_synthetic_dataset(
            root / "syn",
            tasks=["PushCube", "PickCube"],
            episodes_per_pair=4,
            min_steps=30,
            max_steps=40,
            seed=0,
        )
        data = [
            "data.source=demos",
            f"data.dataset_dir={syn}",
            f"data.allocation={ALLOC}",
            "data.shots=1",
            "data.full_demos=3",
            "data.val_fraction=0.25",
        ]
        tok = train_tokenizer(load_recipe("cpu", data + TOKENIZER), root / "tok", progress=False)
        cfg = load_recipe("cpu", data + TOKENIZER + PREDICTOR)
        pred = train_predictor(
            cfg, cfg.predictor, root / "pred", tokenizer_checkpoint=tok, progress=False
        )
        cfg = load_recipe("cpu", data + TOKENIZER + POLICY)
        yield train_policy(
            cfg, cfg.policy, load_conditioning(pred), root / "policy", progress=False
        )
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
