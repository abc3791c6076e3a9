"""Stages I -> II -> III (ground-truth motifs) with tokenizer.model.gripper_channel=true, 2 steps
each, then the Stage II analysis and the gt-motif oracle actor on an expert reference."""

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.embodiment import get_embodiment

from .test_actor import obs
from .test_oracle_gripper import _trajectory
from .tiny_stages import POLICY, PREDICTOR, TOKENIZER, tiny_stage_data


def test_gripper_channel_through_every_stage_and_the_oracle(tmp_path):
    from motif_rl.config import load_recipe
    from motif_rl.policy.conditioning import load_conditioning
    from motif_rl.policy.oracle import load_oracle_actor, write_oracle_checkpoint
    from motif_rl.predictor.analysis import analyze_predictor
    from motif_rl.train.policy import train_policy
    from motif_rl.train.predictor import train_predictor
    from motif_rl.train.tokenizer import train_tokenizer

    torch.set_num_threads(1)
    grip = ["tokenizer.model.gripper_channel=true"]
    with tiny_stage_data(tmp_path) as data:
        tok = train_tokenizer(
            load_recipe("cpu", data + TOKENIZER + grip), tmp_path / "tok", progress=False
        )
        cfg = load_recipe("cpu", data + TOKENIZER + PREDICTOR + grip)
        pred = train_predictor(
            cfg, cfg.predictor, tmp_path / "pred", tokenizer_checkpoint=tok, progress=False
        )
        # Stage II's held-out analysis cuts its windows as the tokenizer says
        report = analyze_predictor(pred, tmp_path / "ana", num_windows=16)
        assert report["metrics"]["all"]["windows"] == 16
        cfg = load_recipe("cpu", data + TOKENIZER + POLICY + grip + ["policy.motif=ground_truth"])
        conditioning = load_conditioning(pred)
        assert conditioning.tokenizer.cfg.step_dim == 10
        policy = train_policy(cfg, cfg.policy, conditioning, tmp_path / "policy", progress=False)

    oracle = write_oracle_checkpoint(policy, tmp_path / "oracle")
    spec = get_embodiment("panda")
    ref = _trajectory(T=40)
    ref.actions = torch.zeros(41, spec.action_dim)
    ref.actions[20:, -1] = spec.gripper_closed
    actor = load_oracle_actor(oracle, "panda", reference=lambda task, seed: ref)
    assert actor.reference.ktc.gripper_channel
    td = obs("panda", B=1)
    td[keys.EPISODE_SEED] = torch.tensor([7])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = actor(td)
    assert out[keys.POSE_WINDOW].shape == (1, 32, 10) and torch.isfinite(out[keys.ACTION]).all()
