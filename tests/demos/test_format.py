"""Round trip of the demo format, and clear errors for corrupt or inconsistent files."""

import json

import h5py
import numpy as np
import pytest

from motif_rl.cli import main
from motif_rl.data.trajectory_check import validate_pair
from motif_rl.data.trajectory_file import DataFormatError, pair_paths
from motif_rl.demos.inspect import inspect_dataset
from motif_rl.envs import make_maniskill_env

pytestmark = pytest.mark.sim


def test_round_trip_matches_the_trajectory_format(tiny_dataset):
    h5_path, json_path = pair_paths(tiny_dataset, "panda", "PushCube")
    meta = json.loads(json_path.read_text())
    assert meta["env_info"]["env_id"] == "Motif-PushCube-panda-v1"
    assert meta["motif"]["format_version"] == 1
    assert (meta["motif"]["robot"], meta["motif"]["task"], meta["motif"]["control_mode"]) == (
        "panda",
        "PushCube",
        "pd_joint_pos",
    )
    assert meta["motif"]["instruction"] == "push the cube to the goal region"
    eps = meta["episodes"]
    assert [e["episode_id"] for e in eps] == [0, 1]
    assert all(e["success"] and e["reset_kwargs"]["seed"] == e["episode_seed"] for e in eps)
    assert [e["episode_seed"] for e in eps] == sorted(
        e["episode_seed"] for e in eps
    )  # generation order
    with h5py.File(h5_path) as f:
        assert sorted(f) == ["traj_0", "traj_1"]
        for k, ep in enumerate(eps):
            g = f[f"traj_{k}"]
            T = ep["elapsed_steps"]
            assert g["actions"].shape == (T, 8) and g["actions"].dtype == np.float32
            assert g["obs/agent/qpos"].shape == (T + 1, 9)
            assert g["obs/extra/motif_tcp_pose"].shape == (T + 1, 7)
            assert g["obs/extra/motif_task_state"].shape == (T + 1, 3, 7)
            np.testing.assert_allclose(g["progress"][()], np.arange(T + 1) / T, rtol=1e-6)
            assert (
                g["success"][-1] and not g["success"][:-1].any()
            )  # the demo ends at its first success
            assert "env_states" in g


def test_recorded_actions_replay_to_success(tiny_dataset):
    """The stored seed + actions regenerate the same successful episode."""
    h5_path, json_path = pair_paths(tiny_dataset, "panda", "PushCube")
    ep = json.loads(json_path.read_text())["episodes"][0]
    env = make_maniskill_env("panda", "PushCube")
    try:
        obs, _ = env.reset(**ep["reset_kwargs"])
        with h5py.File(h5_path) as f:
            actions = f["traj_0/actions"][()]
            tcp0 = f["traj_0/obs/extra/motif_tcp_pose"][0]
        np.testing.assert_allclose(obs["extra"]["motif_tcp_pose"][0].numpy(), tcp0, atol=1e-5)
        for a in actions:
            _, _, _, _, info = env.step(a)
        assert bool(info["success"])
    finally:
        env.close()


def test_inspect_cli_reports_the_pair(tiny_dataset, capsys):
    assert main(["demos", "inspect", str(tiny_dataset)]) == 0
    out = capsys.readouterr().out
    assert "panda/PushCube" in out and "1 pairs readable, 0 problems" in out
    manifest = json.loads((tiny_dataset / "manifest.json").read_text())
    assert manifest["pairs"]["panda/PushCube"]["episodes"] == 2
    assert manifest["versions"]["mani-skill"] == "3.0.1" and "sapien" in manifest["versions"]
    assert manifest["commands"] == ["test"]


def _truncate(h5, js):
    data = h5.read_bytes()
    h5.write_bytes(data[: len(data) // 2])


def _garbage_json(h5, js):
    js.write_text(js.read_text()[:-40])


def _drop_traj(h5, js):
    with h5py.File(h5, "a") as f:
        del f["traj_1"]


def _wrong_control_mode(h5, js):
    meta = json.loads(js.read_text())
    meta["episodes"][0]["control_mode"] = "pd_ee_delta_pose"
    js.write_text(json.dumps(meta))


def _zero_episodes(h5, js):
    meta = json.loads(js.read_text())
    meta["episodes"] = []
    js.write_text(json.dumps(meta))


def _bad_action_dim(h5, js):
    with h5py.File(h5, "a") as f:
        a = f["traj_0/actions"][()]
        del f["traj_0/actions"]
        f["traj_0/actions"] = a[:, :7]


@pytest.mark.parametrize(
    "corrupt,message",
    [
        (_truncate, "unreadable or truncated HDF5"),
        (_garbage_json, "not valid JSON"),
        (_drop_traj, "json/h5 mismatch"),
        (_wrong_control_mode, "does not match the panda embodiment spec"),
        (_zero_episodes, "zero successful episodes"),
        (_bad_action_dim, "actions"),
    ],
)
def test_corrupt_files_give_errors_naming_file_and_pair(dataset_copy, corrupt, message, capsys):
    h5, js = pair_paths(dataset_copy, "panda", "PushCube")
    corrupt(h5, js)
    with pytest.raises(DataFormatError, match=message) as err:
        validate_pair(dataset_copy, "panda", "PushCube")
    assert "panda/PushCube" in str(err.value) and "PushCube." in str(err.value)
    assert main(["demos", "inspect", str(dataset_copy)]) == 1
    assert message.split()[0] in capsys.readouterr().err


def test_partial_dataset_is_reported(dataset_copy):
    manifest = json.loads((dataset_copy / "manifest.json").read_text())
    manifest["pairs"]["panda/PushCube"]["requested"] = 5
    (dataset_copy / "manifest.json").write_text(json.dumps(manifest))
    _, problems = inspect_dataset(dataset_copy)
    assert any("partial, 2/5" in p for p in problems)
