"""The synthetic dataset follows the trajectory format and is deterministic in its seed."""

import json

import h5py
import numpy as np

from motif_rl.data.synthetic import write_synthetic_dataset
from motif_rl.data.trajectory_file import read_episode_arrays, read_pair_file
from motif_rl.embodiment import get_embodiment


def test_format(syn_dir):
    manifest = json.loads((syn_dir / "manifest.json").read_text())
    assert "widowxai/PickCube" in manifest["pairs"]
    meta = json.loads((syn_dir / "xarm6" / "PushCube.json").read_text())
    assert meta["motif"] == {
        "format_version": 1,
        "robot": "xarm6",
        "task": "PushCube",
        "instruction": meta["motif"]["instruction"],
        "control_mode": "pd_joint_pos",
    }
    assert meta["env_info"]["env_id"] == "Motif-PushCube-xarm6-v1"
    assert [e["episode_id"] for e in meta["episodes"]] == list(range(6))
    spec = get_embodiment("xarm6")
    with h5py.File(syn_dir / "xarm6" / "PushCube.h5") as f:
        g = f["traj_0"]
        T = g["actions"].shape[0]
        assert g["actions"].shape == (T, spec.action_dim) and g["actions"].dtype == np.float32
        assert g["obs/agent/qpos"].shape == (T + 1, spec.num_joints)
        assert g["obs/extra/motif_tcp_pose"].shape == (T + 1, 7)
        assert g["obs/extra/motif_task_state"].shape == (T + 1, 3, 7)
        assert g["progress"][-1] == 1.0 and g["success"].dtype == bool
        assert "env_states" in g
    pf = read_pair_file(syn_dir / "xarm6" / "PushCube.h5")
    with h5py.File(pf.h5_path) as f:
        read_episode_arrays(f, pf, pf.episodes[0])  # passes the loader's own checks


def test_deterministic(tmp_path):
    a = write_synthetic_dataset(
        tmp_path / "a", robots=["panda"], tasks=["PushCube"], episodes_per_pair=2, seed=3
    )
    b = write_synthetic_dataset(
        tmp_path / "b", robots=["panda"], tasks=["PushCube"], episodes_per_pair=2, seed=3
    )
    c = write_synthetic_dataset(
        tmp_path / "c", robots=["panda"], tasks=["PushCube"], episodes_per_pair=2, seed=4
    )
    with (
        h5py.File(a / "panda/PushCube.h5") as fa,
        h5py.File(b / "panda/PushCube.h5") as fb,
        h5py.File(c / "panda/PushCube.h5") as fc,
    ):
        assert np.array_equal(
            fa["traj_1/obs/extra/motif_tcp_pose"][()], fb["traj_1/obs/extra/motif_tcp_pose"][()]
        )
        assert not np.array_equal(fa["traj_1/actions"][()][:5], fc["traj_1/actions"][()][:5])
