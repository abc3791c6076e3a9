"""The evaluation runner: real rollouts of a random policy, crash isolation, resume."""

import json

import pytest

from motif_rl.cli import main
from motif_rl.eval.resume import finished_pairs, pair_errors
from motif_rl.eval.runner import EvalRequest, run_evaluation
from motif_rl.seeds import EVAL_SEED_OFFSET

PAIRS = [("panda", "PushCube"), ("widowxai", "PickCube")]


@pytest.mark.sim
def test_random_policy_on_two_pairs_writes_reports(tmp_path):
    out = tmp_path / "eval"
    results = run_evaluation(
        EvalRequest(policy="random", pairs=PAIRS, out=str(out), episodes=2, workers=2),
        progress=False,
    )
    assert set(results["pairs"]) == {"panda/PushCube", "widowxai/PickCube"}
    assert all(p["episodes"] == 2 for p in results["pairs"].values())
    for key in ("global", "transfer", "cross_emb_global", "cross_emb_transfer", "per_robot"):
        assert key in results
    seeds = sorted({e["seed"] for e in results["episodes"]})
    assert seeds == [EVAL_SEED_OFFSET, EVAL_SEED_OFFSET + 1]  # the reported seeds are the ones run
    lengths = {e["length"] for e in results["episodes"]}
    assert lengths == {150, 200}  # episodes run to the time limit (PushCube 150, PickCube 200)
    assert (
        (out / "results.md").exists()
        and (out / "results.csv").exists()
        and (out / "pairs.png").exists()
    )


@pytest.mark.sim
def test_a_crashing_pair_is_reported_and_the_others_finish_then_resume_retries_it(tmp_path):
    out = tmp_path / "eval"
    request = EvalRequest(
        policy="random",
        pairs=PAIRS,
        out=str(out),
        episodes=1,
        workers=2,
        env_factory="fake_envs:dying_on_pick_cube",
    )
    results = run_evaluation(request, progress=False)
    assert list(results["pairs"]) == ["panda/PushCube"]
    errors = pair_errors(out)
    assert [e["pair"] for e in errors] == ["widowxai/PickCube"] and "exit code 3" in errors[0][
        "message"
    ]
    finished = out / "pairs" / "panda__PushCube.json"
    before = (finished.read_bytes(), finished.stat().st_mtime_ns)
    # Resume with the same run: the finished pair is kept as it is, the crashed one retried
    # (this time the simulator raises instead: reported with its message).
    request.env_factory = "fake_envs:raising_on_pick_cube"
    run_evaluation(request, progress=False)
    assert (finished.read_bytes(), finished.stat().st_mtime_ns) == before
    assert "simulated simulator error" in pair_errors(out)[0]["message"]
    assert list(finished_pairs(out)) == ["panda/PushCube"]


def test_bad_requests_are_rejected(tmp_path):
    with pytest.raises(ValueError, match="episodes"):
        EvalRequest(policy="random", pairs=PAIRS, out=str(tmp_path), episodes=0)
    with pytest.raises(ValueError, match="video"):
        EvalRequest(policy="random", pairs=PAIRS, out=str(tmp_path), episodes=2, video=3)


def test_cli_bad_input(tmp_path, capsys):
    assert (
        main(
            ["eval", "--policy", "random", "--pairs", "panda:FlyCube", "--out", str(tmp_path / "e")]
        )
        == 1
    )
    assert "FlyCube" in capsys.readouterr().err
    assert main(["eval", "--policy", str(tmp_path / "nope"), "--out", str(tmp_path / "e")]) == 1
    assert "not a checkpoint directory" in capsys.readouterr().err
    assert (
        main(["eval", "--policy", "random", "--episodes", "0", "--out", str(tmp_path / "e")]) == 1
    )


@pytest.mark.sim
def test_cli_refuses_another_runs_output_dir(tmp_path, capsys):
    out = tmp_path / "e"
    out.mkdir()
    (out / "eval_run.json").write_text(
        json.dumps({"policy": "other", "episodes": 9, "seed": 0, "obs": "state"})
    )
    assert (
        main(
            [
                "eval",
                "--policy",
                "random",
                "--pairs",
                "panda:PushCube",
                "--episodes",
                "1",
                "--out",
                str(out),
            ]
        )
        == 1
    )
    assert "overwrite" in capsys.readouterr().err


@pytest.mark.sim
@pytest.mark.parametrize("robot", ["panda", "xarm6", "widowxai"])
def test_hold_policy_keeps_the_arm_still(robot):
    import torch

    from motif_rl import keys
    from motif_rl.envs import make_env
    from motif_rl.eval.policies import load_policy

    env = make_env(robot, "PushCube", seed=0)
    policy = load_policy("hold", robot, env)
    rollout = env.rollout(20, policy)
    tcp = rollout["next", keys.TCP_POSE][0, :, :3]
    assert (tcp - rollout[keys.TCP_POSE][0, :1, :3]).norm(dim=-1).max() < 0.02
    assert torch.equal(
        rollout[keys.ACTION], policy(rollout.exclude(keys.ACTION))[keys.ACTION]
    )  # deterministic
    env.close()
