"""Creating an env prints none of the known third-party noise (needs the simulator)."""

import subprocess
import sys

import pytest

pytestmark = pytest.mark.sim

NOISE = (
    "No initial pose set for actor builder",
    "precision lowered by casting",
    "sapien_cuda",
    "not installed with git",
)


def test_a_fresh_process_making_an_env_prints_no_known_noise():
    # A fresh interpreter: filters and logger state of the test process do not leak in.
    code = (
        "from motif_rl.envs import make_env\n"
        "env = make_env('panda', 'PushCube', seed=0)\n"
        "env.reset(); env.close(); print('made')\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    assert "made" in out.stdout
    for text in NOISE:
        assert text not in out.stdout + out.stderr, text
