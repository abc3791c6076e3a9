"""Resumable, atomic generation; a pair with zero successes is an error that names it."""

import h5py
import numpy as np
import pytest

from motif_rl.data.trajectory_check import validate_pair
from motif_rl.data.trajectory_file import pair_paths, read_json
from motif_rl.demos.record import PairGenerationError, record_pair

pytestmark = pytest.mark.sim


class _Killed(Exception):
    pass


def _failing_expert(env, seed, hold_steps=0):
    """An expert that never succeeds (resets, takes one step, gives up)."""
    import motif_rl.experts as experts

    env.reset(seed=seed)
    env.step(env.action_space.sample())
    return experts.ExpertResult(False, 1, "no plan [0, 0, 0]")


def test_resume_after_interruption_keeps_committed_demos_and_seeds(dataset_copy):
    h5, js = pair_paths(dataset_copy, "panda", "PushCube")
    with h5py.File(h5) as f:
        first = f["traj_0/actions"][()]
    before = read_json(js)

    def kill_after_one_more(successes, attempts):
        if successes >= 3:
            raise _Killed  # like Ctrl-C right after the 3rd success was committed

    with pytest.raises(_Killed):
        record_pair(
            dataset_copy,
            "panda",
            "PushCube",
            num=5,
            commit_every=1,
            on_progress=kill_after_one_more,
        )
    mid = validate_pair(dataset_copy, "panda", "PushCube")
    assert mid.episodes == 3  # committed work survives the kill, and the files are consistent
    assert not list(dataset_copy.glob(".scratch-*")) and not list(h5.parent.glob(".*.tmp"))

    state = record_pair(dataset_copy, "panda", "PushCube", num=5)
    assert state.episodes == 5
    after = validate_pair(dataset_copy, "panda", "PushCube")
    assert after.seeds[:2] == [e["episode_seed"] for e in before["episodes"]]
    assert len(set(after.seeds)) == 5 and after.seeds == sorted(after.seeds)
    assert after.attempts >= 5
    with h5py.File(h5) as f:
        np.testing.assert_array_equal(f["traj_0/actions"][()], first)  # old demos untouched
    assert (
        record_pair(dataset_copy, "panda", "PushCube", num=5).attempts == after.attempts
    )  # nothing to do


def test_seed_mismatch_on_resume_is_refused(dataset_copy):
    with pytest.raises(PairGenerationError, match="--seed 0"):
        record_pair(dataset_copy, "panda", "PushCube", num=3, base_seed=7)


def test_zero_successes_is_an_error_naming_the_pair(tmp_path, monkeypatch):
    import motif_rl.experts as experts

    monkeypatch.setattr(experts, "run_expert", _failing_expert)
    with pytest.raises(
        PairGenerationError,
        match=r"pair panda/PullCube: zero successful episodes in 3 expert attempts",
    ):
        record_pair(tmp_path, "panda", "PullCube", num=2, max_attempts=3)
    assert not pair_paths(tmp_path, "panda", "PullCube")[1].exists()


def test_generate_cli_reports_failed_pairs(tmp_path, monkeypatch, capsys):
    import motif_rl.experts as experts
    from motif_rl.cli import main

    monkeypatch.setattr(experts, "run_expert", _failing_expert)
    rc = main(
        [
            "demos",
            "generate",
            "--robots",
            "panda",
            "--tasks",
            "PullCube",
            "--num",
            "1",
            "--out",
            str(tmp_path / "d"),
            "--max-attempts",
            "1",
        ]
    )
    assert rc == 1
    assert "zero successful episodes" in capsys.readouterr().err


def test_generate_cli_rejects_unknown_names(tmp_path, capsys):
    from motif_rl.cli import main

    assert (
        main(["demos", "generate", "--robots", "robbie", "--num", "1", "--out", str(tmp_path)]) == 2
    )
    assert "unknown robot 'robbie'" in capsys.readouterr().err


def test_episodes_solved_at_reset_are_not_kept(tmp_path, monkeypatch):
    import motif_rl.experts as experts

    def instant_success(env, seed, hold_steps=0):
        env.reset(seed=seed)
        env.step(env.action_space.sample())
        return experts.ExpertResult(True, 1)

    monkeypatch.setattr(experts, "run_expert", instant_success)
    with pytest.raises(PairGenerationError, match=r"zero successful episodes.*trivial episode"):
        record_pair(tmp_path, "panda", "PickCube", num=1, max_attempts=2)
