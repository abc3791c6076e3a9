"""Loading round trip (h5 -> memmap buffer -> rows), the on-disk cache, and bad-input errors."""

import json
import shutil

import h5py
import numpy as np
import pytest
import torch

from motif_rl import keys
from motif_rl.data.buffer import load_demonstrations, padded_dims
from motif_rl.data.split import SplitSpec
from motif_rl.data.synthetic import write_synthetic_dataset
from motif_rl.data.trajectory_file import DataFormatError
from motif_rl.embodiment import get_embodiment, robot_index
from motif_rl.envs.spec import instruction_index, list_tasks

SPLIT = SplitSpec(
    allocation={
        "panda": {"PushCube": "few", "PickCube": "full"},
        "widowxai": {"PushCube": "full", "PickCube": "few"},
    },
    shots=2,
    full_demos=4,
)


def test_round_trip_matches_the_h5_file(syn_dir, cache_root):
    ds = load_demonstrations(syn_dir, SPLIT, cache_root=cache_root, progress=False)
    assert ds.num_episodes == 2 + 4 + 4 + 2 and not ds.from_cache
    rec = next(
        e for e in ds.episodes if e.robot == "widowxai" and e.task == "PickCube" and e.position == 1
    )
    rows = ds.data[rec.start : rec.start + rec.length]
    spec = get_embodiment("widowxai")
    with h5py.File(syn_dir / "widowxai" / "PickCube.h5") as f:
        g = f[f"traj_{rec.maniskill_episode_id}"]
        T = g["actions"].shape[0]
        assert rec.length == T + 1
        assert torch.equal(rows[keys.TCP_POSE], torch.from_numpy(g["obs/extra/motif_tcp_pose"][()]))
        proprio = np.concatenate((g["obs/agent/qpos"][()], g["obs/agent/qvel"][()]), -1)
        assert torch.allclose(rows[keys.PROPRIO][:, : spec.proprio_dim], torch.from_numpy(proprio))
        assert (rows[keys.PROPRIO][:, spec.proprio_dim :] == 0).all()  # zero-padded to P_max
        assert torch.equal(
            rows[keys.ACTION][:T, : spec.action_dim], torch.from_numpy(g["actions"][()])
        )
        assert torch.equal(
            rows[keys.ACTION][T], rows[keys.ACTION][T - 1]
        )  # the last row repeats a_{T-1}
        assert torch.equal(rows[keys.PROGRESS], torch.from_numpy(g["progress"][()]))
        assert torch.equal(rows[keys.TERMINATED][1:, 0], torch.from_numpy(g["terminated"][()]))
    assert rows[keys.DONE][:, 0].tolist() == [False] * T + [True]
    assert (rows[keys.ROBOT_ID] == robot_index("widowxai")).all()
    assert (rows[keys.TASK_ID] == list_tasks().index("PickCube")).all()
    assert (rows[keys.INSTRUCTION_ID] == instruction_index("PickCube")).all()
    assert (rows[keys.EPISODE_ID] == rec.episode_id).all()
    assert rows[keys.TASK_STATE_MASK][0].tolist() == [True, True, False]  # PickCube: cube + goal
    assert ds.data[keys.PROPRIO].shape[-1] == padded_dims()[0]
    assert ds.instructions[instruction_index("PickCube")]
    assert ds.manifest()["pairs"]["widowxai/PickCube"]["train_positions"] == [0, 1]


def test_second_load_maps_the_cache(syn_dir, cache_root):
    first = load_demonstrations(syn_dir, SPLIT, cache_root=cache_root, progress=False)
    second = load_demonstrations(syn_dir, SPLIT, cache_root=cache_root, progress=False)
    assert not first.from_cache and second.from_cache
    assert second.cache_dir == first.cache_dir
    assert (first.data == second.data).all()
    other = load_demonstrations(
        syn_dir,
        SplitSpec(allocation=SPLIT.allocation, shots=3, full_demos=4),
        cache_root=cache_root,
        progress=False,
    )
    assert not other.from_cache and other.cache_dir != first.cache_dir  # another K is another cache


def test_cache_invalidated_when_a_file_changes(tmp_path, cache_root):
    d = write_synthetic_dataset(
        tmp_path / "d",
        robots=["panda"],
        tasks=["PushCube"],
        episodes_per_pair=3,
        min_steps=5,
        max_steps=8,
    )
    a = load_demonstrations(d, cache_root=cache_root, progress=False)
    write_synthetic_dataset(
        d,
        robots=["panda"],
        tasks=["PushCube"],
        episodes_per_pair=3,
        min_steps=5,
        max_steps=8,
        seed=1,
    )
    b = load_demonstrations(d, cache_root=cache_root, progress=False)
    assert not b.from_cache and b.cache_dir != a.cache_dir


def test_rgb_is_loaded_when_present(tmp_path, cache_root):
    d = write_synthetic_dataset(
        tmp_path / "rgb",
        robots=["panda"],
        tasks=["PushCube"],
        episodes_per_pair=2,
        min_steps=5,
        max_steps=6,
        rgb=True,
    )
    ds = load_demonstrations(d, cache_root=cache_root, progress=False)
    assert ds.rgb_keys == (keys.RGB_BASE,)
    assert ds.data[keys.RGB_BASE].dtype == torch.uint8 and ds.data[keys.RGB_BASE].shape[1:] == (
        16,
        16,
        3,
    )


def _copy(syn_dir, tmp_path, robot="panda", task="PushCube"):
    d = tmp_path / "bad"
    (d / robot).mkdir(parents=True)
    for ext in ("h5", "json"):
        shutil.copy(syn_dir / robot / f"{task}.{ext}", d / robot / f"{task}.{ext}")
    return d, d / robot / f"{task}.h5", d / robot / f"{task}.json"


def test_missing_tcp_poses(syn_dir, tmp_path, cache_root):
    d, h5, _ = _copy(syn_dir, tmp_path)
    with h5py.File(h5, "a") as f:
        del f["traj_2/obs/extra/motif_tcp_pose"]
    with pytest.raises(DataFormatError, match=r"panda/PushCube, traj_2.*missing TCP poses"):
        load_demonstrations(d, cache_root=cache_root, progress=False)


def test_nan_values(syn_dir, tmp_path, cache_root):
    d, h5, _ = _copy(syn_dir, tmp_path)
    with h5py.File(h5, "a") as f:
        a = f["traj_1/actions"][()]
        a[3, 0] = np.nan
        f["traj_1/actions"][...] = a
    with pytest.raises(
        DataFormatError,
        match=r"panda/PushCube, traj_1.*'actions' holds NaN/inf \(first at step 3\)",
    ):
        load_demonstrations(d, cache_root=cache_root, progress=False)


def test_mixed_control_modes(syn_dir, tmp_path, cache_root):
    d, _, js = _copy(syn_dir, tmp_path)
    meta = json.loads(js.read_text())
    meta["episodes"][1]["control_mode"] = "pd_ee_delta_pose"
    js.write_text(json.dumps(meta))
    with pytest.raises(DataFormatError, match=r"panda/PushCube.*mixed control modes"):
        load_demonstrations(d, cache_root=cache_root, progress=False)


def test_truncated_h5(syn_dir, tmp_path, cache_root):
    d, h5, _ = _copy(syn_dir, tmp_path)
    data = h5.read_bytes()
    h5.write_bytes(data[: len(data) // 3])
    with pytest.raises(DataFormatError, match=r"panda/PushCube.*corrupt or truncated"):
        load_demonstrations(d, cache_root=cache_root, progress=False)


def test_corrupt_json_and_missing_group(syn_dir, tmp_path, cache_root):
    d, h5, js = _copy(syn_dir, tmp_path)
    with h5py.File(h5, "a") as f:
        del f["traj_4"]
    with pytest.raises(DataFormatError, match=r"panda/PushCube.*no group traj_4"):
        load_demonstrations(d, cache_root=cache_root, progress=False)
    js.write_text("{ not json")
    with pytest.raises(DataFormatError, match=r"PushCube.json: not valid JSON"):
        load_demonstrations(d, cache_root=cache_root, progress=False)


def test_wrong_action_dim(syn_dir, tmp_path, cache_root):
    d, h5, _ = _copy(syn_dir, tmp_path)
    with h5py.File(h5, "a") as f:
        a = f["traj_0/actions"][()]
        del f["traj_0/actions"]
        f["traj_0/actions"] = a[:, :5]
    with pytest.raises(DataFormatError, match=r"traj_0.*'actions' has shape"):
        load_demonstrations(d, cache_root=cache_root, progress=False)


def test_empty_or_missing_dir(tmp_path, cache_root):
    with pytest.raises(DataFormatError, match="does not exist"):
        load_demonstrations(tmp_path / "nope", cache_root=cache_root)
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataFormatError, match="no <robot>/<Task>.h5"):
        load_demonstrations(tmp_path / "empty", cache_root=cache_root)
