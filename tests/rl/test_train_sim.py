"""Short real SB3 runs: SAC with save/resume, PPO, the refined actor in a TorchRL collector and
in motif-rl eval's rollout."""

import json

import pytest
import torch
from safetensors.torch import load_file
from torchrl.collectors import Collector
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.envs.utils import ExplorationType

from motif_rl import keys
from motif_rl.config.residual import PPOSection, ResidualConfig, SACSection
from motif_rl.rl.train import ResumeError, prepare_run_dir, train_residual

pytestmark = pytest.mark.sim

ROBOT, TASK = "widowxai", "PushCube"
SMALL_SAC = SACSection(learning_starts=50, batch_size=32, buffer_size=1_000, net_arch=[32, 32])


def _cfg(**kw):
    base = {
        "policy": "hold",
        "robot": ROBOT,
        "task": TASK,
        "eval_episodes": 0,
        "progress_bar": False,
        "checkpoint_every": 80,
        "alpha": 0.2,
        "sac": SMALL_SAC,
    }
    return ResidualConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory):
    """160 SAC steps (one 150-step episode), then resumed to 200 (progressive exploration over the
    first 100)."""
    out = tmp_path_factory.mktemp("sac")
    first = train_residual(_cfg(steps=160, progressive_steps=100), out)
    weights_160 = load_file(str(out / "checkpoints" / "step_00000160" / "model.safetensors"))
    second = train_residual(_cfg(steps=200, progressive_steps=100), out, resume=True)
    return out, first, second, weights_160


def test_sac_run_saves_and_resumes(sac_run):
    out, first, second, weights_160 = sac_run
    assert first["env_steps"] == 160 and second["env_steps"] == 200
    assert (out / "checkpoints" / "LATEST").read_text().strip() == "step_00000200"
    assert json.loads((out / "sb3" / "step_00000200" / "state.json").read_text())["step"] == 200
    weights_200 = load_file(str(out / "checkpoints" / "step_00000200" / "model.safetensors"))
    assert weights_200.keys() == weights_160.keys()
    assert any(
        not torch.equal(weights_160[k], weights_200[k]) for k in weights_160
    )  # training went on after the resume
    # the episode finished before the resume stays on the curve (a resume starts a new episode)
    assert (
        first["training_episodes"] == second["training_episodes"] == 1
        and (out / "learning_curve.png").is_file()
    )
    assert any((out / "tb").rglob("events.out.tfevents*"))


def test_resume_refuses_another_pair_and_a_fresh_run_refuses_an_old_dir(sac_run):
    out = sac_run[0]
    with pytest.raises(ResumeError, match="different pair"):
        prepare_run_dir(_cfg(task="PullCube"), out, resume=True)
    with pytest.raises(ResumeError, match="--resume"):
        prepare_run_dir(_cfg(), out, resume=False)


def test_ppo_smoke(tmp_path):
    report = train_residual(
        _cfg(
            algo="ppo",
            steps=200,
            ppo=PPOSection(n_steps=100, batch_size=50, n_epochs=2, net_arch=[32, 32]),
        ),
        tmp_path,
    )
    assert report["env_steps"] == 200
    assert (tmp_path / "checkpoints" / "step_00000200" / "model.safetensors").is_file()
    assert not (
        tmp_path / "sb3" / "step_00000200" / "replay_buffer.pkl"
    ).exists()  # on-policy: no buffer


def test_refined_actor_runs_in_a_torchrl_collector(sac_run):
    from motif_rl.envs import make_env
    from motif_rl.eval.policies import load_policy

    out = sac_run[0]
    env = TransformedEnv(make_env(ROBOT, TASK, seed=7), InitTracker())
    actor = load_policy(
        str(out), ROBOT, env
    )  # a run dir resolves to its LATEST checkpoint, via ACTOR_LOADERS["residual"]
    collector = Collector(
        env,
        actor,
        frames_per_batch=20,
        total_frames=20,
        exploration_type=ExplorationType.DETERMINISTIC,
    )
    try:
        batch = next(iter(collector))
    finally:
        collector.shutdown()
    base, action = batch[keys.BASE_ACTION], batch[keys.ACTION]
    limit = actor.action_map.alpha * (actor.action_map.high - actor.action_map.low) / 2
    assert batch.shape[-1] == 20
    assert bool(((action - base).abs() <= limit + 1e-5).all())
    assert bool(((action - base).abs() > 0).any())  # the trained residual does act


def test_refined_policy_evaluates_through_motif_rl_eval(sac_run, tmp_path):
    from motif_rl.eval.runner import EvalRequest, rollout_pair

    request = EvalRequest(
        policy=str(sac_run[0]), pairs=[(ROBOT, TASK)], out=str(tmp_path), episodes=1
    )
    (record,) = rollout_pair(request, ROBOT, TASK)
    assert record.length == 150 and record.seed >= 1_000_000
