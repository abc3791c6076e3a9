"""Distributed evaluation under torchrun (2 gloo ranks): pairs sharded over the ranks into one
output dir, rank 0 writes the report; the GPU-parallel sim option refuses to run without CUDA."""

import json
import os
import sys
from pathlib import Path

import pytest
import torch

from motif_rl.eval.resume import finished_pairs, pair_errors
from motif_rl.eval.runner import EvalRequest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from test_ddp_training import torchrun  # noqa: E402

PAIRS = "panda:PushCube,xarm6:PushCube"


def _run(tmp_path, factory: str, pairs: str = PAIRS, timeout: float = 240):
    out = tmp_path / "eval"
    env = {"PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    run = torchrun(2, str(HERE / "eval_job.py"), str(out), factory, pairs, env=env, timeout=timeout)
    assert run.returncode == 0, run.stderr[-4000:]
    return out, run.stdout


def test_pairs_are_sharded_over_the_ranks(tmp_path):
    out, stdout = _run(tmp_path, "eval_job:raising_with_rank")
    by = {e["pair"]: e["message"] for e in pair_errors(out)}
    assert set(by) == {"panda/PushCube", "xarm6/PushCube"}
    assert (
        "evaluated by rank 0" in by["panda/PushCube"]
        and "evaluated by rank 1" in by["xarm6/PushCube"]
    )  # pending[rank::world]
    assert (
        "RANK0 ResultsError" in stdout and stdout.count("RANK0") == 1
    )  # rank 0 alone builds the report
    assert json.loads((out / "eval_run.json").read_text())["policy"] == "random"


@pytest.mark.sim
def test_two_ranks_evaluate_real_rollouts_into_one_report(tmp_path):
    out, stdout = _run(tmp_path, "motif_rl.envs:make_env", timeout=400)
    assert 'RANK0 RESULTS ["panda/PushCube", "xarm6/PushCube"]' in stdout
    results = json.loads((out / "results.json").read_text())
    assert set(results["pairs"]) == {"panda/PushCube", "xarm6/PushCube"} and all(
        p["episodes"] == 1 for p in results["pairs"].values()
    )
    assert (
        set(finished_pairs(out)) == {"panda/PushCube", "xarm6/PushCube"}
        and (out / "results.md").is_file()
    )


def test_gpu_sim_option_needs_cuda(tmp_path):
    if torch.cuda.is_available():
        req = EvalRequest(
            policy="random",
            pairs=[("panda", "PushCube")],
            out=str(tmp_path),
            episodes=3,
            num_envs=2,
        )
        assert req.identity()["sim_backend"] == "physx_cuda"
    else:
        with pytest.raises(ValueError, match="--num-envs 2 needs CUDA"):
            EvalRequest(
                policy="random",
                pairs=[("panda", "PushCube")],
                out=str(tmp_path),
                episodes=3,
                num_envs=2,
            )
    with pytest.raises(ValueError, match="--num-envs must be >= 1"):
        EvalRequest(policy="random", pairs=[("panda", "PushCube")], out=str(tmp_path), num_envs=0)
    assert (
        "sim_backend"
        not in EvalRequest(
            policy="random", pairs=[("panda", "PushCube")], out=str(tmp_path)
        ).identity()
    )  # CPU runs resume as before


@pytest.mark.sim
@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA (ManiSkill's GPU sim)")
def test_gpu_sim_runs_several_episodes_per_batch(tmp_path):
    from motif_rl.eval.runner import run_evaluation
    from motif_rl.seeds import eval_seed

    results = run_evaluation(
        EvalRequest(
            policy="random",
            pairs=[("panda", "PushCube")],
            out=str(tmp_path / "e"),
            episodes=5,
            num_envs=4,
            workers=1,
        ),
        progress=False,
    )
    assert results["pairs"]["panda/PushCube"]["episodes"] == 5
    assert sorted(e["seed"] for e in results["episodes"]) == [
        eval_seed(0, i) for i in range(5)
    ]  # the padding episodes are not recorded
