"""scripts/merge_evals.py: one evaluation from the pairs of several, each robot's pairs from the
eval dir that ran them; refused when the sources evaluated different things or overlap."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from motif_rl.eval.metrics import EpisodeOutcome
from motif_rl.eval.resume import rebuild_results, save_pair

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "merge_evals.py"
ALLOCATION = {"panda": {"PushCube": "few"}, "xarm6": {"PushCube": "full"}}


def _eval_dir(root: Path, wins: dict[str, int], test_time: dict, policy: str = "/ckpt") -> Path:
    """A motif-rl eval dir with 4 episodes per pair, ``wins[robot]`` of them successes."""
    root.mkdir(parents=True)
    for robot, n in wins.items():
        episodes = [
            EpisodeOutcome(robot, "PushCube", 1_000_000 + i, i < n, i < n, 100, float(i))
            for i in range(4)
        ]
        save_pair(root, episodes, few=ALLOCATION[robot]["PushCube"] == "few")
    rebuild_results(root, ALLOCATION, {"method": "policy", "test_time": test_time})
    identity = {"policy": policy, "episodes": 4, "seed": 0, "obs": "state", "test_time": test_time}
    (root / "eval_run.json").write_text(json.dumps(identity))
    return root


def _merge(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, check=False
    )


def test_each_robot_comes_from_its_source_and_the_settings_are_recorded(tmp_path):
    a = _eval_dir(tmp_path / "a", {"panda": 4, "xarm6": 0}, {"policy.actor.n_action_steps": 12})
    b = _eval_dir(tmp_path / "b", {"panda": 1, "xarm6": 3}, {"policy.actor.n_action_steps": 16})
    merged_tt = {
        "policy.actor.n_action_steps": 12,
        "policy.actor.n_action_steps_by_robot": {"xarm6": 16},
    }
    out = tmp_path / "merged"
    done = _merge(
        "--out", str(out), "--take", f"{a}=panda", "--take", f"{b}=xarm6",
        "--test-time", json.dumps(merged_tt),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    results = json.loads((out / "results.json").read_text())
    pairs = {k: v["successes_once"] for k, v in results["pairs"].items()}
    assert pairs == {"panda/PushCube": 4, "xarm6/PushCube": 3}
    assert results["metadata"]["test_time"] == merged_tt
    assert [s["robots"] for s in results["metadata"]["merged_from"]] == [["panda"], ["xarm6"]]


def test_sources_of_other_policies_overlapping_pairs_or_an_existing_out_are_refused(tmp_path):
    a = _eval_dir(tmp_path / "a", {"panda": 4, "xarm6": 0}, {})
    other = _eval_dir(tmp_path / "other", {"panda": 1, "xarm6": 3}, {}, policy="/another")
    tt = "{}"
    bad = _merge("--out", str(tmp_path / "m1"), "--take", f"{a}=panda", "--take", f"{other}=xarm6",
                 "--test-time", tt)  # fmt: skip
    assert bad.returncode != 0 and "not mergeable" in bad.stderr
    twice = _merge("--out", str(tmp_path / "m2"), "--take", f"{a}=panda", "--take", f"{a}=panda",
                   "--test-time", tt)  # fmt: skip
    assert twice.returncode != 0 and "comes from both" in twice.stderr
    (tmp_path / "m3").mkdir()
    exists = _merge("--out", str(tmp_path / "m3"), "--take", f"{a}=panda", "--test-time", tt)
    assert exists.returncode != 0 and "exists" in exists.stderr


@pytest.mark.parametrize("take", ["nodir", "=panda"])
def test_a_malformed_take_is_refused(tmp_path, take):
    done = _merge("--out", str(tmp_path / "m"), "--take", take, "--test-time", "{}")
    assert done.returncode != 0
