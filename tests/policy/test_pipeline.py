"""Stages I -> II -> III end to end with the real loops and loaders (2 steps each), then the
actor."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.checkpoint import CheckpointError
from motif_rl.policy.actor import load_actor
from motif_rl.policy.conditioning import load_conditioning

from .test_actor import obs
from .tiny_stages import tiny_stage_data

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
    from motif_rl.train.policy import train_policy
    from motif_rl.train.predictor import train_predictor
    from motif_rl.train.tokenizer import train_tokenizer

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("pipeline")
    with tiny_stage_data(root) as data:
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
