"""What num_envs / eval_num_envs change in a run, checked on the CPU: the evaluations'
EvalRequest and --resume."""

import pytest
import torch

from motif_rl.config.residual import ResidualConfig
from motif_rl.rl.train import ResumeError, evaluate, prepare_run_dir


@pytest.fixture
def cuda_claimed(monkeypatch):
    """Configs with num_envs > 1 are accepted (nothing here builds a GPU sim)."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)


def test_evaluations_step_eval_num_envs_episodes_at_once(monkeypatch, tmp_path, cuda_claimed):
    import motif_rl.eval.runner as runner

    seen = []
    monkeypatch.setattr(
        runner,
        "run_evaluation",
        lambda request, progress=True: seen.append(request) or {"pairs": {}},
    )
    cfg = ResidualConfig(
        robot="widowxai", task="PushCube", eval_num_envs=16, eval_episodes=32, progress_bar=False
    )
    assert evaluate(cfg, "hold", tmp_path / "eval_before", "base") == {"pairs": {}}
    (request,) = seen
    assert (
        request.num_envs == 16
        and request.episodes == 32
        and request.pairs == [("widowxai", "PushCube")]
    )
    assert (
        request.identity()["sim_backend"] == "physx_cuda"
    )  # a GPU-sim evaluation never resumes a CPU one


def test_resume_refuses_another_num_envs(tmp_path, cuda_claimed):
    cfg = ResidualConfig(robot="widowxai", task="PushCube")
    prepare_run_dir(cfg, tmp_path, resume=False)
    with pytest.raises(
        ResumeError,
        match=r"different pair/base/algorithm/num_envs \(num_envs: 1 in the run, 4 asked\)",
    ):
        prepare_run_dir(
            ResidualConfig(robot="widowxai", task="PushCube", num_envs=4), tmp_path, resume=True
        )
    paths, sb3_ckpt = prepare_run_dir(cfg, tmp_path, resume=True)
    assert paths.root == tmp_path and sb3_ckpt is None


def test_resume_refuses_changed_learning_settings_and_names_them(tmp_path):
    cfg = ResidualConfig(robot="widowxai", task="PushCube")
    prepare_run_dir(cfg, tmp_path, resume=False)
    before = (tmp_path / "residual_run.json").read_text()
    changed = ResidualConfig(robot="widowxai", task="PushCube", alpha=0.3)
    changed.sac.gamma = 0.8
    expected = r"alpha: 0.05 in the run, 0.3 asked; sac.gamma: 0.9 in the run, 0.8 asked"
    with pytest.raises(ResumeError, match=expected):
        prepare_run_dir(changed, tmp_path, resume=True)
    assert (tmp_path / "residual_run.json").read_text() == before  # nothing overwritten
    # what a resume may change: its length, its time budget, its evaluation
    longer = ResidualConfig(
        robot="widowxai", task="PushCube", steps=200_000, max_train_minutes=30, eval_episodes=10
    )
    paths, _ = prepare_run_dir(longer, tmp_path, resume=True)
    assert paths.root == tmp_path


def test_a_base_never_trained_on_the_pair_is_refused(monkeypatch):
    import motif_rl.eval.policies as policies
    from motif_rl.rl.train import check_base_policy

    monkeypatch.setattr(policies, "load_policy", lambda spec, robot, env, test_time=None: object())
    monkeypatch.setattr(policies, "policy_allocation", lambda spec: {"panda": {"PushCube": "few"}})
    check_base_policy("/ckpt", "panda", "PushCube")  # trained on it: accepted
    with pytest.raises(ValueError, match=r"not trained on panda/StackCube.*panda/PushCube"):
        check_base_policy("/ckpt", "panda", "StackCube")
    with pytest.raises(ValueError, match=r"not trained on xarm6/PushCube"):
        check_base_policy("/ckpt", "xarm6", "PushCube")


def test_a_base_at_zero_percent_gets_a_warning_with_what_to_try(capsys):
    from motif_rl.rl.train import warn_if_never_succeeds

    cfg = ResidualConfig(policy="/ckpt", robot="widowxai", task="PickCube")
    pair = {"episodes": 50, "successes_once": 0}
    warn_if_never_succeeds({"pairs": {"widowxai/PickCube": pair}}, cfg)
    out = capsys.readouterr().out
    assert "solves 0/50" in out and "joint_offset_rad=0.15" in out and "--policy hold" in out
    warn_if_never_succeeds({"pairs": {"widowxai/PickCube": {**pair, "successes_once": 3}}}, cfg)
    assert capsys.readouterr().out == ""


def test_time_budget_stops_training_and_counts_resumed_seconds():
    from motif_rl.rl.callbacks import TimeBudget

    clock = {"s": 0.0}
    budget = TimeBudget(60.0, lambda: clock["s"])
    assert budget._on_step() and not budget.stopped
    clock["s"] = 60.0
    assert budget._on_step() is False and budget.stopped
    assert TimeBudget(0.0, lambda: 1e9)._on_step()  # 0 = no limit


def test_curve_rows_keep_their_wall_time_through_csv(tmp_path):
    from motif_rl.rl.callbacks import read_curve, write_curve

    row = {
        "env_steps": 150,
        "episode_return": 12.5,
        "episode_length": 150,
        "success_once": 1,
        "success_at_end": 0,
        "train_seconds": 42.0,
        "agent_steps": 150,
    }
    write_curve(tmp_path / "curve.csv", [row])
    assert read_curve(tmp_path / "curve.csv") == [row]
    old = tmp_path / "old.csv"  # a curve from before the column existed
    old.write_text(
        "env_steps,episode_return,episode_length,success_once,success_at_end\n1,2,3,0,0\n"
    )
    (r,) = read_curve(old)
    assert r["env_steps"] == 1 and r["train_seconds"] != r["train_seconds"]  # NaN
    assert r["agent_steps"] == 1  # one SB3 step per env step before noise-space runs


def test_joint_offset_bound_is_the_same_radians_on_every_joint():
    from motif_rl.rl.mdp import JointOffsetBound

    low = torch.tensor([-6.28, -2.0, -1.0, 0.0])  # two joints of different ranges, a gripper
    high = torch.tensor([6.28, 2.0, 1.0, 0.8])
    alpha = JointOffsetBound((0.1, 0.1, 0.1, 0.05), joint_offset_rad=0.05).resolve(low, high)
    half = (high - low) / 2
    torch.testing.assert_close(alpha[:-1] * half[:-1], torch.full((3,), 0.05))  # 0.05 rad each
    assert alpha[-1].item() == pytest.approx(0.05)  # the gripper keeps its normalised alpha
    with pytest.raises(ValueError, match="joint_offset_rad must be >= 0"):
        ResidualConfig(joint_offset_rad=-0.1)
