"""LeRobot v3.0 export -> import gives the trajectory arrays back; the layout follows LeRobot's
schema; data-only robots register and refuse a simulator."""

import json

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

from motif_rl.data.trajectory_file import find_pair_files, read_episode_arrays, read_pair_file
from motif_rl.lerobot import schema
from motif_rl.lerobot.importer import ImportOptions, import_lerobot


def _episodes(root):
    """{pair: [(seed, instruction, arrays), ...]} of a motif-rl dataset, in file order."""
    out = {}
    for path in find_pair_files(root):
        pf = read_pair_file(path)
        with h5py.File(pf.h5_path, "r") as f:
            out[pf.pair] = [
                (ep.seed, pf.instruction, read_episode_arrays(f, pf, ep, cameras=pf.cameras))
                for ep in pf.episodes
            ]
    return out


def test_export_writes_lerobot_v3_layout(exported):
    root = exported / "panda"
    info = json.loads((root / schema.INFO_PATH).read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 20
    assert info["total_episodes"] == 4 and info["total_tasks"] == 2
    feats = info["features"]
    assert feats["observation.state"]["shape"] == [18]  # panda: [qpos, qvel], J = 9
    assert feats["action"]["shape"] == [8]
    assert feats["observation.tcp_pose"]["names"] == schema.TCP_NAMES
    assert {"timestamp", "frame_index", "episode_index", "index", "task_index"} <= set(feats)
    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    assert data.num_rows == info["total_frames"]
    assert data.schema.field("observation.state").type.list_size == 18
    eps = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [e["dataset_from_index"] for e in eps[1:]] == [e["dataset_to_index"] for e in eps[:-1]]
    assert eps[-1]["dataset_to_index"] == info["total_frames"]
    tasks = pq.read_table(root / "meta/tasks.parquet")
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    assert set(tasks.column("task").to_pylist()) == {e["tasks"][0] for e in eps}
    stats = json.loads((root / schema.STATS_PATH).read_text())
    assert len(stats["action"]["mean"]) == 8 and stats["action"]["count"] == [data.num_rows]


def test_round_trip_gives_identical_arrays(syn_dir, exported, tmp_path):
    for robot in ("panda", "xarm6"):
        summary = import_lerobot(exported / robot, robot, tmp_path / robot)
        assert not summary.data_only and summary.pairs == {"PullCube": 2, "PushCube": 2}
        want = {k: v for k, v in _episodes(syn_dir).items() if k.startswith(robot + "/")}
        got = _episodes(tmp_path / robot)
        assert list(got) == list(want)
        for pair in want:
            assert len(got[pair]) == len(want[pair])
            for (s0, i0, a), (s1, i1, b) in zip(want[pair], got[pair]):
                assert (s0, i0) == (s1, i1)
                assert sorted(a) == sorted(b)
                for key in a:
                    np.testing.assert_array_equal(a[key], b[key], err_msg=f"{pair} {key}")
                    assert a[key].dtype == b[key].dtype, key


def test_videos_round_trip_within_h264_loss(rgb_dir, tmp_path):
    from motif_rl.lerobot.export import export_lerobot

    export_lerobot(rgb_dir, tmp_path / "lr")
    info = json.loads((tmp_path / "lr/panda" / schema.INFO_PATH).read_text())
    video = info["features"]["observation.images.base_camera"]
    assert video["dtype"] == "video" and video["shape"] == [16, 16, 3]
    assert (
        tmp_path / "lr/panda/videos/observation.images.base_camera/chunk-000/file-000.mp4"
    ).stat().st_size > 0
    import_lerobot(tmp_path / "lr/panda", "panda", tmp_path / "back")
    want, got = _episodes(rgb_dir)["panda/PushCube"], _episodes(tmp_path / "back")["panda/PushCube"]
    for (_, _, a), (_, _, b) in zip(want, got):
        assert b["rgb/base_camera"].shape == a["rgb/base_camera"].shape
        err = np.abs(a["rgb/base_camera"].astype(int) - b["rgb/base_camera"]).mean()
        assert err < 4.0, err  # lossy h264, but the same frames in the same order
        np.testing.assert_array_equal(a["actions"], b["actions"])


def test_new_robot_becomes_a_data_only_embodiment(exported, tmp_path, forget_robots):
    from motif_rl.embodiment import get_embodiment, load_plugins
    from motif_rl.embodiment.data_only import (
        NoSimulatorError,
        is_data_only,
        register_data_only_file,
        require_simulator,
    )

    forget_robots.append("armx")
    summary = import_lerobot(exported / "xarm6", "armx", tmp_path / "armx")
    assert summary.data_only and summary.robot_file == tmp_path / "armx/embodiments/armx.json"
    spec = get_embodiment("armx")
    assert is_data_only(spec) and spec.action_dim == 7 and spec.num_joints == 12
    assert (tmp_path / "armx/envs/robots/armx.yaml").exists()
    # the file registers again as a plugin (same spec: a no-op) and every pair reads back
    assert register_data_only_file(summary.robot_file) is spec
    load_plugins([str(summary.robot_file)])
    pairs = _episodes(tmp_path / "armx")
    assert sorted(pairs) == ["armx/PullCube", "armx/PushCube"]
    with pytest.raises(NoSimulatorError, match="data-only embodiment"):
        require_simulator(spec)
    from motif_rl.envs.factory import make_maniskill_env

    with pytest.raises(NoSimulatorError, match="no simulator"):
        make_maniskill_env("armx", "PushCube")


URDF = """<robot name="two_link">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tcp"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="tip" type="fixed"><parent link="l2"/><child link="tcp"/>
    <origin xyz="0.2 0 0"/></joint>
</robot>"""


def _foreign_dataset(root, n_eps=2, frames=6):
    """A LeRobot dataset as another tool writes it: joint positions only (3 = 2 arm + gripper),
    no TCP pose, no motif notes, one task."""
    import pyarrow as pa

    from motif_rl.io import atomic_write_json
    from motif_rl.lerobot.parquet import column, write_table, write_tasks

    feats = {"observation.state": schema.vector_feature(3, ["j1", "j2", "gripper"]),
             "action": schema.vector_feature(3)}  # fmt: skip
    info = schema.empty_info(10, feats, "two_link", use_videos=False)
    info.update(total_episodes=n_eps, total_frames=n_eps * frames, total_tasks=1)
    atomic_write_json(root / schema.INFO_PATH, info)
    write_tasks(root / schema.TASKS_PATH, ["fold the towel"])
    n = n_eps * frames
    t = np.linspace(0, 1, n, dtype=np.float32)
    state = np.stack([t, 0.5 * t, (t > 0.5).astype(np.float32)], -1)
    cols = {
        "observation.state": column(state, "float32"),
        "action": column(np.roll(state, -1, 0), "float32"),
        "timestamp": column(np.tile(np.arange(frames) / 10, n_eps), "float32"),
        "frame_index": column(np.tile(np.arange(frames), n_eps), "int64"),
        "episode_index": column(np.repeat(np.arange(n_eps), frames), "int64"),
        "index": column(np.arange(n), "int64"),
        "task_index": column(np.zeros(n), "int64"),
    }
    write_table(root / "data/chunk-000/file-000.parquet", cols)
    write_table(
        root / "meta/episodes/chunk-000/file-000.parquet",
        {
            "episode_index": pa.array(range(n_eps), type=pa.int64()),
            "tasks": pa.array([["fold the towel"]] * n_eps),
            "length": pa.array([frames] * n_eps, type=pa.int64()),
        },
    )
    return root, state


def test_foreign_dataset_with_urdf_forward_kinematics(tmp_path, forget_robots):
    forget_robots.append("towelbot")
    (tmp_path / "arm.urdf").write_text(URDF)
    src, state = _foreign_dataset(tmp_path / "towels")
    opts = ImportOptions(urdf=str(tmp_path / "arm.urdf"), tcp_link="tcp")
    summary = import_lerobot(src, "towelbot", tmp_path / "out", opts)
    assert summary.data_only and summary.pairs == {"FoldTheTowel": 2}
    assert (tmp_path / "out/envs/tasks/FoldTheTowel.yaml").exists()  # a data-only task
    (_, instruction, ep), _ = _episodes(tmp_path / "out")["towelbot/FoldTheTowel"]
    assert instruction == "fold the towel"
    assert ep["actions"].shape == (5, 3) and ep["qpos"].shape == (6, 3)  # N frames -> N-1 actions
    np.testing.assert_allclose(ep["qvel"][:, 0], np.gradient(state[:6, 0], 0.1), rtol=1e-5)
    q1, q2 = state[:6, 0], state[:6, 1]
    x = 0.3 * np.cos(q1) + 0.2 * np.cos(q1 + q2)
    y = 0.3 * np.sin(q1) + 0.2 * np.sin(q1 + q2)
    np.testing.assert_allclose(ep["tcp_pose"][:, 0], x, atol=1e-5)
    np.testing.assert_allclose(ep["tcp_pose"][:, 1], y, atol=1e-5)
    np.testing.assert_allclose(ep["tcp_pose"][:, 2], 0.1, atol=1e-6)
    np.testing.assert_allclose(ep["tcp_pose"][:, 3], np.cos((q1 + q2) / 2), atol=1e-5)  # qw
    assert ep["success"][-1] and not ep["success"][:-1].any()  # demos end in success
