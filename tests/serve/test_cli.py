"""``motif-rl serve``: argument errors exit 2 with the fix; ``--check`` runs one real episode."""

import pytest

from motif_rl.cli import main


def test_unservable_policies_and_unknown_robots_exit_2(capsys, tmp_path):
    assert main(["serve", "--policy", str(tmp_path / "nothing"), "--robot", "panda"]) == 2
    assert "not a checkpoint directory" in capsys.readouterr().err
    assert main(["serve", "--policy", "hold", "--robot", "ur5"]) == 2
    assert "registered robots" in capsys.readouterr().err
    assert main(["serve", "--policy", "random", "--robot", "panda"]) == 2
    assert "serve 'hold' or a checkpoint" in capsys.readouterr().err


def test_a_taken_port_is_a_clear_error(capsys):
    import zmq

    ctx = zmq.Context()
    sock = ctx.socket(zmq.REP)
    port = sock.bind_to_random_port("tcp://127.0.0.1")
    try:
        assert main(["serve", "--policy", "hold", "--robot", "panda", "--port", str(port)]) == 1
        assert "another server on that port?" in capsys.readouterr().err
    finally:
        sock.close(linger=0)
        ctx.term()


@pytest.mark.sim
def test_check_runs_one_simulated_episode_through_the_server(capsys):
    code = main(["serve", "--policy", "hold", "--robot", "panda", "--check", "--task", "PushCube"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "[serve --check] panda/PushCube: success_once=False" in out  # hold never pushes
    assert "(150 steps)" in out and "latency per chunk (loopback round trip, 150 chunks)" in out


@pytest.mark.sim
def test_check_of_a_checkpoint_picks_a_task_it_was_trained_on(policy_ckpt, capsys):
    from motif_rl.serve.check import default_task

    assert default_task(str(policy_ckpt), "panda") == "PushCube"  # ALLOC: panda PushCube few
    assert main(["serve", "--policy", str(policy_ckpt), "--robot", "panda", "--check"]) == 0
    out = capsys.readouterr().out
    print(out)
    from motif_rl.checkpoint import load_checkpoint

    n = load_checkpoint(policy_ckpt).config["policy"]["actor"]["n_action_steps"]
    assert f"chunks (16, 8), execute {n} per chunk" in out
    chunks = -(-150 // n)  # a PushCube episode is 150 steps: one chunk per n of them
    assert "[serve --check] panda/PushCube: success_once=" in out and f"{chunks} chunks" in out


def test_the_foreground_server_answers_and_stops_cleanly_on_sigterm():
    import re
    import signal
    import subprocess
    import sys

    import numpy as np

    from motif_rl.serve import PolicyClient

    proc = subprocess.Popen(
        [sys.executable, "-m", "motif_rl.cli", "serve", "--policy", "hold", "--robot", "panda"]
        + ["--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        lines = [proc.stdout.readline(), proc.stdout.readline()]
        port = re.search(r"listening on tcp://127\.0\.0\.1:(\d+) \(loopback only\)", lines[1])
        assert port, lines
        with PolicyClient(f"tcp://127.0.0.1:{port.group(1)}", timeout_s=30) as client:
            chunk = client.act({"robot": "panda", "proprio": np.ones(18, np.float32)})
        assert chunk.shape == (1, 8)
        proc.send_signal(signal.SIGTERM)
        rest, _ = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0 and "stopped after 1 requests (0 errors)" in rest
