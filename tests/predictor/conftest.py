"""A small synthetic dataset (with 16x16 RGB) and a tiny Stage I checkpoint trained for 2 steps."""

import pytest
import torch

from tests.policy.tiny_stages import ALLOC, TOKENIZER, private_motif_dirs

TINY_PREDICTOR = [
    "predictor.model.dim=16",
    "predictor.model.depth=1",
    "predictor.model.heads=2",
    "predictor.model.dim_head=8",
    "predictor.encoders.context_dim=16",
    "predictor.encoders.state_hidden=16",
    "predictor.encoders.fixed_dim=8",
    "predictor.train.batch_size=8",
    "predictor.train.log_every=1",
    "predictor.eval_windows=48",
]


@pytest.fixture(scope="session")
def stage2_env(tmp_path_factory):
    """Dataset dir, data overrides and a tiny tokenizer checkpoint; caches under a temp dir."""
    from motif_rl.config import load_recipe
    from motif_rl.data.synthetic import write_synthetic_dataset
    from motif_rl.train.tokenizer import train_tokenizer

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("stage2")
    with private_motif_dirs(root):
        syn = write_synthetic_dataset(
            root / "syn",
            tasks=["PushCube", "PickCube"],
            episodes_per_pair=6,
            min_steps=30,
            max_steps=45,
            seed=0,
            rgb=True,
        )
        data = [
            "data.source=demos",
            f"data.dataset_dir={syn}",
            f"data.allocation={ALLOC}",
            "data.shots=2",
            "data.full_demos=4",
            "data.val_fraction=0.25",
        ]
        tok = train_tokenizer(
            load_recipe("cpu", data + TOKENIZER), root / "tokenizer", progress=False
        )
        yield {
            "root": root,
            "data": data,
            "tokenizer": tok,
            "overrides": data + TOKENIZER + TINY_PREDICTOR,
        }
