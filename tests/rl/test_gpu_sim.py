"""Residual RL on ManiSkill's GPU-parallel sim (num_envs > 1): needs CUDA, skipped without it.

Each check runs in a fresh process: SAPIEN enables GPU PhysX only before any other PhysX use
in a process, and the CPU-sim tests of this suite may already have run in this one.
"""

import json
import subprocess
import sys

import pytest
import torch

pytestmark = [
    pytest.mark.sim,
    pytest.mark.cuda,
    pytest.mark.skipif(
        not torch.cuda.is_available(), reason="needs CUDA (ManiSkill's GPU sim, physx_cuda)"
    ),
]

ROBOT, TASK = "widowxai", "PushCube"

VEC_ENV_CHECK = f"""
import numpy as np, torch
from motif_rl.rl.vec_env import BatchedResidualVecEnv
vec = BatchedResidualVecEnv({ROBOT!r}, {TASK!r}, "hold", num_envs=4, alpha=0.2)
assert vec.pair_env.device.type == "cuda" and vec.pair_env.maniskill_env.device.type == "cuda"
vec.seed(0)
obs = vec.reset()
assert obs.shape == (4, vec.layout.dim), obs.shape
zeros = np.zeros((4, vec.layout.action_dim), np.float32)
for _ in range(5):
    proposed = vec.base_action.copy()
    obs, reward, done, infos = vec.step(zeros)
    assert np.array_equal(vec.last_action, proposed)  # zero residual = the base action, row by row
assert np.isfinite(obs).all() and reward.shape == (4,) and not done.any() and len(infos) == 4
ones = np.ones((4, vec.layout.action_dim), np.float32)
proposed = vec.base_action.copy()
vec.step(ones)
rs = vec.residual_action
limit = (rs.alpha * (rs.high - rs.low) / 2).numpy()
assert (np.abs(vec.last_action - proposed) <= limit + 1e-5).all()
vec.close()
print("VEC_ENV_OK")
"""


def test_batched_vec_env_on_the_gpu_sim():
    proc = subprocess.run(
        [sys.executable, "-c", VEC_ENV_CHECK], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0 and "VEC_ENV_OK" in proc.stdout, (
        proc.stdout[-3000:] + proc.stderr[-3000:]
    )


def test_sac_200_steps_with_4_gpu_envs_and_gpu_evaluation(tmp_path):
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "motif_rl.cli",
        "residual",
        "--policy",
        "hold",
        "--robot",
        ROBOT,
        "--task",
        TASK,
        "--steps",
        "200",
        "--out",
        str(out),
        "num_envs=4",
        "eval_episodes=4",
        "eval_num_envs=4",
        "device=cuda",
        "progress_bar=false",
        "checkpoint_every=100",
        "alpha=0.2",
        "sac.learning_starts=50",
        "sac.batch_size=32",
        "sac.buffer_size=1000",
        "sac.net_arch=[32,32]",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = json.loads((out / "report.json").read_text())
    assert report["env_steps"] == 200
    assert (out / "checkpoints" / "step_00000200" / "model.safetensors").is_file()
    for stage in ("eval_before", "eval_after/step_00000200"):
        results = json.loads((out / stage / "results.json").read_text())
        assert results["pairs"][f"{ROBOT}/{TASK}"]["episodes"] == 4
