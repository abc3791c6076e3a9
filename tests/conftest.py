"""Shared test set-up: one torch thread (CI has 2 cores), quiet ManiSkill warnings, and the one
tiny real MOTIF policy checkpoint of the session (:func:`policy_ckpt`)."""

import logging
import warnings

import pytest
import torch

torch.set_num_threads(1)
logging.getLogger("mani_skill").setLevel(logging.ERROR)
warnings.filterwarnings("ignore", module="gymnasium")


@pytest.fixture(autouse=True)
def _robot_registry_isolated():
    """Robots a test registers (plugins, data-only robots) do not leak into later tests: the
    checkpoints those write would carry them in their robot table."""
    from motif_rl.embodiment import registry

    saved = dict(registry._REGISTRY)
    yield
    registry._REGISTRY.clear()
    registry._REGISTRY.update(saved)


@pytest.fixture(scope="session")
def policy_ckpt(tmp_path_factory):
    """A tiny real MOTIF policy checkpoint (Stage I -> II -> III, 2 steps each, on the synthetic
    data of ``tests/policy/tiny_stages.py``); its manifest names the Stage II checkpoint it
    needs. Trained once per session (``serve/``, ``rl/``); ``policy/test_actor.py`` has its own."""
    from motif_rl.config import load_recipe
    from motif_rl.policy.conditioning import load_conditioning
    from motif_rl.train.policy import train_policy
    from motif_rl.train.predictor import train_predictor
    from motif_rl.train.tokenizer import train_tokenizer
    from tests.policy.tiny_stages import POLICY, PREDICTOR, TOKENIZER, tiny_stage_data

    root = tmp_path_factory.mktemp("policy-ckpt")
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
