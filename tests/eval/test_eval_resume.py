"""A partial evaluation resumes from its finished pairs and never overwrites them."""

import json

import pytest

from motif_rl.eval.metrics import EpisodeOutcome
from motif_rl.eval.protocol import PAPER_ALLOCATION, select_pairs
from motif_rl.eval.results import ResultsError, load_results
from motif_rl.eval.resume import (
    OutputDirInUse,
    claim_output_dir,
    finished_pairs,
    pair_errors,
    pending_pairs,
    rebuild_results,
    save_pair,
    save_pair_error,
)
from motif_rl.seeds import eval_seed

IDENTITY = {"policy": "runs/motif-k5/policy", "episodes": 4, "seed": 0}


def episodes(robot, task, wins):
    return [
        EpisodeOutcome(robot, task, eval_seed(0, i), i < wins, i < wins, 30, float(i < wins))
        for i in range(4)
    ]


def fake_eval(out, pairs, crash=None):
    """What the eval runner does: skip finished pairs, save each new one, record crashes,
    rebuild."""
    for robot, task in pending_pairs(out, pairs):
        if (robot, task) == crash:
            save_pair_error(out, robot, task, eval_seed(0, 2), "RuntimeError: simulated env crash")
            continue
        save_pair(
            out,
            episodes(robot, task, wins=len(task) % 5),
            few=PAPER_ALLOCATION[robot][task] == "few",
        )
    return rebuild_results(out, PAPER_ALLOCATION, metadata={"method": "motif", "shots": 5})


def test_resume_runs_only_the_missing_pairs(tmp_path):
    out = tmp_path / "eval"
    pairs = select_pairs("all")
    assert claim_output_dir(out, IDENTITY) is False
    first = fake_eval(out, pairs[:7], crash=pairs[5])
    assert first["complete"] is False and len(first["pairs"]) == 6
    assert first["errors"] == [
        {
            "pair": "panda/StackCube",
            "seed": eval_seed(0, 2),
            "message": "RuntimeError: simulated env crash",
        }
    ]
    stamps = {p: (out / "pairs" / p.name).stat().st_mtime_ns for p in (out / "pairs").iterdir()}
    before = {p.name: p.read_text() for p in (out / "pairs").iterdir()}

    assert claim_output_dir(out, IDENTITY) is True  # same run: resume
    assert pending_pairs(out, pairs) == [pairs[5], *pairs[7:]]
    final = fake_eval(out, pairs)
    assert final["complete"] is True and len(final["pairs"]) == 18 and final["errors"] == []
    assert {p.name: p.read_text() for p in (out / "pairs").iterdir() if p.name in before} == before
    assert all((out / "pairs" / p.name).stat().st_mtime_ns == t for p, t in stamps.items())
    assert load_results(out) == final
    assert len(final["episodes"]) == 18 * 4
    assert final["pairs"]["xarm6/PullCube"]["success_once"] == 75.0  # 3 of 4 (len("PullCube") % 5)
    assert final["pairs"]["widowxai/StackCube"]["successes_once"] == 4


def test_a_finished_pair_is_never_overwritten(tmp_path):
    save_pair(tmp_path, episodes("panda", "PushCube", 1), few=True)
    path = tmp_path / "pairs" / "panda__PushCube.json"
    before = path.read_text()
    with pytest.raises(FileExistsError, match="finished"):
        save_pair(tmp_path, episodes("panda", "PushCube", 4), few=True)
    assert path.read_text() == before
    assert finished_pairs(tmp_path)["panda/PushCube"][0].successes_once == 1
    assert sorted(p.name for p in (tmp_path / "pairs").iterdir()) == ["panda__PushCube.json"]


def test_a_crashed_pair_is_retried_and_its_error_cleared(tmp_path):
    save_pair_error(tmp_path, "xarm6", "PullCube", 1_000_003, "worker died")
    assert pair_errors(tmp_path)[0]["pair"] == "xarm6/PullCube"
    assert pending_pairs(tmp_path, [("xarm6", "PullCube")]) == [("xarm6", "PullCube")]
    save_pair(tmp_path, episodes("xarm6", "PullCube", 2), few=True)
    assert pair_errors(tmp_path) == [] and pending_pairs(tmp_path, [("xarm6", "PullCube")]) == []


def test_output_dir_of_another_run_is_refused_unless_overwrite(tmp_path):
    claim_output_dir(tmp_path, IDENTITY)
    save_pair(tmp_path, episodes("panda", "PushCube", 1), few=True)
    rebuild_results(tmp_path, PAPER_ALLOCATION)
    other = {**IDENTITY, "policy": "runs/dp-k5/policy"}
    with pytest.raises(OutputDirInUse, match="another evaluation run.*--overwrite"):
        claim_output_dir(tmp_path, other)
    assert finished_pairs(tmp_path)  # nothing was touched
    assert claim_output_dir(tmp_path, other, overwrite=True) is False
    assert finished_pairs(tmp_path) == {} and not (tmp_path / "results.json").exists()
    assert json.loads((tmp_path / "eval_run.json").read_text())["policy"] == "runs/dp-k5/policy"


def test_results_without_a_run_file_are_refused(tmp_path):
    save_pair(tmp_path, episodes("panda", "PushCube", 1), few=True)
    with pytest.raises(OutputDirInUse, match="unknown run"):
        claim_output_dir(tmp_path, IDENTITY)


def test_corrupt_pair_file_names_the_file(tmp_path):
    (tmp_path / "pairs").mkdir()
    bad = tmp_path / "pairs" / "panda__PushCube.json"
    bad.write_text("{truncated")
    with pytest.raises(ResultsError, match="panda__PushCube.json"):
        finished_pairs(tmp_path)
    bad.write_text(json.dumps({"pair": "panda/PushCube"}))
    with pytest.raises(ResultsError, match="not a finished-pair file"):
        finished_pairs(tmp_path)
    with pytest.raises(ResultsError, match="no finished pairs"):
        rebuild_results(tmp_path / "empty", PAPER_ALLOCATION)


def test_zero_episodes_cannot_finish_a_pair(tmp_path):
    with pytest.raises(ValueError, match="at least one"):
        save_pair(tmp_path, [], few=True)
    assert not (tmp_path / "pairs").exists() or not list((tmp_path / "pairs").iterdir())
