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
from .tiny_stages import POLICY, PREDICTOR, TOKENIZER, tiny_stage_data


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
