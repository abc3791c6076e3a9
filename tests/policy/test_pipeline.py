"""Stages I -> II -> III end to end with the real loops and loaders (2 steps each), then the
actor."""

import os

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.checkpoint import CheckpointError
from motif_rl.policy.actor import load_actor
from motif_rl.policy.conditioning import load_conditioning

from .test_actor import obs

ALLOC = (
    "{panda: {PushCube: few, PickCube: full}, xarm6: {PushCube: full, PickCube: full}, "
    "widowxai: {PushCube: full, PickCube: few}}"
)
TOKENIZER = [
    "tokenizer.model.d_model=16",
    "tokenizer.model.latent_dim=8",
    "tokenizer.model.encoder_layers=1",
    "tokenizer.model.decoder_layers=1",
    "tokenizer.model.num_heads=2",
    "tokenizer.model.codebook_size=16",
    "tokenizer.model.discriminator_hidden=16",
    "tokenizer.train.batch_size=8",
    "tokenizer.train.max_steps=2",
]
PREDICTOR = [
    "predictor.model.dim=16",
    "predictor.model.depth=1",
    "predictor.model.heads=2",
    "predictor.model.dim_head=8",
    "predictor.encoders.context_dim=16",
    "predictor.encoders.state_hidden=16",
    "predictor.encoders.fixed_dim=8",
    "predictor.train.batch_size=8",
    "predictor.train.max_steps=2",
    "predictor.eval_windows=16",
]
POLICY = [
    "policy.model.hidden_size=16",
    "policy.model.num_layers=1",
    "policy.model.num_heads=2",
    "policy.model.projector_hidden=16",
    "policy.model.time_frequency_dim=16",
    "policy.train.batch_size=8",
    "policy.train.max_steps=2",
    "policy.train.val_batches=1",
]


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    from motif_rl.config import load_recipe
    from motif_rl.data.synthetic import write_synthetic_dataset
    from motif_rl.train.policy import train_policy
    from motif_rl.train.predictor import train_predictor
    from motif_rl.train.tokenizer import train_tokenizer

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("pipeline")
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
        out = {}
        for name, seed in (("a", 0), ("b", 1)):  # two tokenizers -> two predictors
            tok = train_tokenizer(
                load_recipe("cpu", data + TOKENIZER + [f"seed={seed}"]),
                root / f"tok_{name}",
                progress=False,
            )
            cfg = load_recipe("cpu", data + TOKENIZER + PREDICTOR + [f"seed={seed}"])
            pcfg = cfg.predictor
            out[f"predictor_{name}"] = train_predictor(
                cfg, pcfg, root / f"pred_{name}", tokenizer_checkpoint=tok, progress=False
            )
        cfg = load_recipe("cpu", data + TOKENIZER + POLICY)
        pcfg = cfg.policy
        out["policy"] = train_policy(
            cfg, pcfg, load_conditioning(out["predictor_a"]), root / "policy", progress=False
        )
        yield out
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def test_actor_loads_its_predictor_from_the_manifest(pipeline):
    actor = load_actor(
        pipeline["policy"], "panda"
    )  # Stage II (and its tokenizer) come from the recorded checkpoint
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = actor(obs("panda", B=1))
    assert (
        td[keys.POLICY_ACTION_CHUNK].shape == (1, 16, 8) and torch.isfinite(td[keys.ACTION]).all()
    )
    plan = actor.actor(obs("panda", B=1))  # the inner chain shows every stage's output
    assert plan[keys.MOTIF_Z_Q].shape == (1, 16, 8) and plan[keys.MOTIF_CODES].shape == (1, 16)
    assert plan[keys.CONTEXT_TOKENS].shape[-1] == 16 and plan[keys.ACTION_CHUNK].shape == (1, 16, 8)


def test_predictor_of_another_tokenizer_is_refused(pipeline):
    with pytest.raises(CheckpointError, match="another Stage I tokenizer"):
        load_actor(
            pipeline["policy"], "panda", conditioning=load_conditioning(pipeline["predictor_b"])
        )
