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
