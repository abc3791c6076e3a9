"""--hold-steps: recorded in the pair json and the manifest; extending with another value is
refused without touching the files; the CLI flag reaches GenerateConfig."""

import h5py
import numpy as np
import pytest

from motif_rl.data.trajectory_check import validate_pair
from motif_rl.data.trajectory_file import MANIFEST, pair_paths, read_json, write_json
from motif_rl.demos.generate import GenerateConfig, generate
from motif_rl.demos.record import PairGenerationError, record_pair

pytestmark = pytest.mark.sim


def _snapshot(root):
    return {p: p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_held_demos_are_longer_by_k_and_record_the_setting(tiny_dataset, tmp_path):
    out = tmp_path / "held"
    cfg = GenerateConfig(
        out=out, robots=["panda"], tasks=["PushCube"], num=1, hold_steps=4, command="test"
    )
    assert generate(cfg) == {}
    validate_pair(out, "panda", "PushCube", full=True)  # last step still a success, shapes
    h5, js = pair_paths(out, "panda", "PushCube")
    plain_h5, plain_js = pair_paths(tiny_dataset, "panda", "PushCube")
    ep, plain = read_json(js)["episodes"][0], read_json(plain_js)["episodes"][0]
    assert ep["episode_seed"] == plain["episode_seed"]
    assert ep["elapsed_steps"] == plain["elapsed_steps"] + 4
    with h5py.File(h5) as f, h5py.File(plain_h5) as g:
        actions, plain_actions = f["traj_0/actions"][()], g["traj_0/actions"][()]
        success = f["traj_0/success"][()]
    n = len(plain_actions)
    np.testing.assert_array_equal(actions[:n], plain_actions)
    np.testing.assert_array_equal(actions[n:], np.repeat(actions[n - 1 : n], 4, axis=0))
    assert success[n - 1 :].all()
    assert read_json(js)["motif"]["generation"]["hold_steps"] == 4
    assert read_json(out / MANIFEST)["hold_steps"] == 4
    assert read_json(tiny_dataset / MANIFEST)["hold_steps"] == 0
    assert generate(cfg) == {}  # the same setting resumes (nothing to do)


def test_extending_a_pair_with_other_hold_steps_is_refused_untouched(dataset_copy):
    before = _snapshot(dataset_copy)
    with pytest.raises(PairGenerationError) as err:
        record_pair(dataset_copy, "panda", "PushCube", num=3, hold_steps=5)
    msg = str(err.value)
    assert "\n" not in msg
    assert "--hold-steps 0, this run uses --hold-steps 5" in msg and "new --out" in msg
    assert _snapshot(dataset_copy) == before


def test_extending_a_dataset_with_other_hold_steps_is_refused_untouched(dataset_copy, capsys):
    from motif_rl.cli import main

    before = _snapshot(dataset_copy)
    argv = ["demos", "generate", "--robots", "panda", "--tasks", "PullCube", "--num", "1"]
    rc = main([*argv, "--out", str(dataset_copy), "--hold-steps", "3"])  # a pair not there yet
    err = capsys.readouterr().err
    assert rc == 1
    assert f"dataset {dataset_copy} was generated with --hold-steps 0" in err
    assert "this run uses --hold-steps 3; generate into a new --out directory" in err
    assert _snapshot(dataset_copy) == before
    assert not pair_paths(dataset_copy, "panda", "PullCube")[1].exists()


def test_files_without_a_recorded_value_count_as_zero(dataset_copy):
    _, js = pair_paths(dataset_copy, "panda", "PushCube")
    for path, drop in ((js, "pair"), (dataset_copy / MANIFEST, "manifest")):
        meta = read_json(path)
        if drop == "pair":
            del meta["motif"]["generation"]["hold_steps"]
        else:
            del meta["hold_steps"]
        write_json(path, meta)
    assert record_pair(dataset_copy, "panda", "PushCube", num=2).episodes == 2  # 0 == 0
    with pytest.raises(PairGenerationError, match="--hold-steps 0, this run uses --hold-steps 2"):
        record_pair(dataset_copy, "panda", "PushCube", num=2, hold_steps=2)
    with pytest.raises(PairGenerationError, match="--hold-steps 0, this run uses --hold-steps 2"):
        generate(
            GenerateConfig(
                out=dataset_copy, robots=["panda"], tasks=["PushCube"], num=2, hold_steps=2
            )
        )


def test_cli_hold_steps_reaches_the_config(tmp_path, monkeypatch, capsys):
    import motif_rl.demos.generate as gen
    from motif_rl.cli import main

    seen = []
    monkeypatch.setattr(gen, "generate", lambda cfg: seen.append(cfg) or {})
    argv = ["demos", "generate", "--robots", "panda", "--tasks", "PushCube", "--num", "1"]
    assert main([*argv, "--out", str(tmp_path / "a"), "--hold-steps", "7"]) == 0
    assert main([*argv, "--out", str(tmp_path / "b")]) == 0
    assert [c.hold_steps for c in seen] == [7, 0]
    assert main([*argv, "--out", str(tmp_path / "c"), "--hold-steps", "-1"]) == 2
    assert "--hold-steps must be >= 0, got -1" in capsys.readouterr().err
    assert len(seen) == 2


def test_a_layout_whose_success_does_not_survive_the_hold_is_kept_without_it(
    tiny_dataset, tmp_path, monkeypatch
):
    import motif_rl.experts as experts

    real = experts.run_expert

    def success_never_survives(env, seed, task=None, hold_steps=0):
        result = real(env, seed, task, hold_steps=hold_steps)
        if hold_steps:  # as a peg tipping over while held: the episode ends unsolved
            result.success, result.reason = False, f"{experts.LOST_WHILE_HOLDING} [test]"
        return result

    monkeypatch.setattr(experts, "run_expert", success_never_survives)
    state = record_pair(tmp_path, "panda", "PushCube", num=1, hold_steps=4)
    assert (state.episodes, state.attempts, state.unheld) == (1, 1, 1)
    validate_pair(tmp_path, "panda", "PushCube", full=True)
    meta = read_json(pair_paths(tmp_path, "panda", "PushCube")[1])
    plain = read_json(pair_paths(tiny_dataset, "panda", "PushCube")[1])["episodes"][0]
    ep = meta["episodes"][0]
    assert ep["episode_seed"] == plain["episode_seed"]  # the same layout, not the next seed
    assert ep["elapsed_steps"] == plain["elapsed_steps"] and ep["held_steps"] == 0
    assert meta["motif"]["generation"]["unheld_episodes"] == 1
    assert meta["motif"]["generation"]["failures"] == {}


def test_held_episodes_record_their_hold(tmp_path):
    record_pair(tmp_path, "panda", "PushCube", num=1, hold_steps=3)
    meta = read_json(pair_paths(tmp_path, "panda", "PushCube")[1])
    assert meta["episodes"][0]["held_steps"] == 3
    assert meta["motif"]["generation"]["unheld_episodes"] == 0
