"""Issue 22 for evaluations (no simulator): concurrent runs into one --out, stale error files,
the split a checkpoint was trained with, a bad --out, file modes."""

import json
import os
import stat
import sys
from pathlib import Path

import pytest

from motif_rl.checkpoint import MODEL_FILE
from motif_rl.cli import main
from motif_rl.eval.metrics import EpisodeOutcome
from motif_rl.eval.policies import policy_allocation
from motif_rl.eval.protocol import select_pairs
from motif_rl.eval.resume import (
    claim_output_dir,
    pair_errors,
    rebuild_results,
    save_pair,
    save_pair_error,
)
from motif_rl.seeds import eval_seed
from tests.concurrency import run_twice

HERE = Path(__file__).parent
IDENTITY = {"policy": "random", "episodes": 2, "seed": 0, "obs": "state"}


def _outcomes(robot, task):
    return [EpisodeOutcome(robot, task, eval_seed(0, i), i == 0, i == 0, 30, 1.0) for i in range(2)]


def test_two_evaluations_into_one_out_both_succeed_and_leave_no_error(tmp_path):
    out = tmp_path / "E"
    codes, logs = run_twice([sys.executable, str(HERE / "fake_eval_process.py"), str(out)])
    assert codes == [0, 0], logs
    assert not (out / "errors").exists() or not list((out / "errors").glob("*.json"))
    assert any("[eval] waiting for evaluation into" in log for log in logs), logs
    results = json.loads((out / "results.json").read_text())
    assert sorted(results["pairs"]) == ["panda/PickCube", "panda/PushCube"]


def test_an_error_file_of_a_finished_pair_is_cleared(tmp_path):
    claim_output_dir(tmp_path, IDENTITY)
    save_pair(tmp_path, _outcomes("panda", "PushCube"), few=True)
    save_pair_error(tmp_path, "panda", "PushCube", None, "FileExistsError: lost the race")
    assert pair_errors(tmp_path) == []  # not reported: the pair is finished
    assert claim_output_dir(tmp_path, IDENTITY) is True  # resuming clears the file itself
    assert not (tmp_path / "errors" / "panda__PushCube.json").exists()


def _trained_policy(tmp_path, allocation, shots=5):
    """A checkpoint dir whose manifest is shaped like train.provenance.run_manifest's."""
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / MODEL_FILE).write_bytes(b"")
    manifest = {
        "stage": "policy",
        "dataset": {"shots": shots, "full_demos": 50, "allocation": allocation},
        "split": "train",
    }
    (ckpt / "manifest.json").write_text(json.dumps(manifest))
    return str(ckpt)


def test_eval_uses_the_split_the_policy_was_trained_with(tmp_path):
    ckpt = _trained_policy(tmp_path, {"panda": {"PushCube": "full", "PickCube": "none"}})
    allocation = policy_allocation(ckpt)
    assert allocation == {"panda": {"PushCube": "full"}}
    assert select_pairs("all", allocation) == [("panda", "PushCube")]
    out = tmp_path / "eval"
    claim_output_dir(out, IDENTITY)
    save_pair(out, _outcomes("panda", "PushCube"), few=False)
    results = rebuild_results(out, allocation)
    assert results["pairs"]["panda/PushCube"]["few"] is False  # the paper table says Few
    assert results["transfer"] is None


def test_pairs_outside_the_trained_split_are_refused_up_front(tmp_path, capsys):
    ckpt = _trained_policy(tmp_path, {"panda": {"PushCube": "full"}})
    out = tmp_path / "eval"
    code = main(["eval", "--policy", ckpt, "--pairs", "panda:PickCube", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "unknown pair(s) panda/PickCube" in err
    assert "was trained with the split of: panda/PushCube" in err
    assert not out.exists()  # nothing started


def test_eval_into_an_existing_file_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "afile"
    out.write_text("x")
    code = main(["eval", "--policy", "random", "--pairs", "panda:PushCube", "--out", str(out)])
    assert code == 1 and "is an existing file, not a folder" in capsys.readouterr().err
    assert out.read_text() == "x"


def test_every_eval_output_gets_the_usual_mode(tmp_path):
    from motif_rl.eval.report import write_run_report

    old = os.umask(0o022)
    try:
        claim_output_dir(tmp_path, IDENTITY)
        save_pair(tmp_path, _outcomes("panda", "PushCube"), few=True)
        save_pair_error(tmp_path, "panda", "PickCube", None, "RuntimeError: x")
        write_run_report(tmp_path, rebuild_results(tmp_path, {"panda": {"PushCube": "few"}}))
    finally:
        os.umask(old)
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(files) >= 6
    modes = {str(p.relative_to(tmp_path)): oct(stat.S_IMODE(p.stat().st_mode)) for p in files}
    assert set(modes.values()) == {"0o644"}, modes


@pytest.mark.parametrize("word", ["eval", "report"])
def test_cli_groups_still_parse(word):
    with pytest.raises(SystemExit):
        main([word, "--help"])
