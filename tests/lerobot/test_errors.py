"""Bad LeRobot input gets an error that names the file or feature and the fix; the CLI exits 1."""

import json
import shutil

import pytest

from motif_rl.lerobot import schema
from motif_rl.lerobot.importer import ImportOptions, import_lerobot
from motif_rl.lerobot.schema import LeRobotFormatError


@pytest.fixture()
def copy(exported, tmp_path):
    dst = tmp_path / "panda"
    shutil.copytree(exported / "panda", dst)
    return dst


def _edit_info(root, fn):
    path = root / schema.INFO_PATH
    info = json.loads(path.read_text())
    fn(info)
    path.write_text(json.dumps(info))


def test_missing_info_json_names_the_file(exported, tmp_path):
    with pytest.raises(LeRobotFormatError, match=r"meta/info.json is missing") as err:
        import_lerobot(tmp_path, "panda", tmp_path / "out")
    assert "not a LeRobot dataset root" in str(err.value)
    # the parent of per-robot exports: the message names the datasets inside
    with pytest.raises(LeRobotFormatError, match="panda, xarm6"):
        import_lerobot(exported, "panda", tmp_path / "out")


def test_old_codebase_version_says_how_to_convert(copy, tmp_path):
    _edit_info(copy, lambda i: i.update(codebase_version="v2.1"))
    with pytest.raises(LeRobotFormatError, match="convert_dataset_v21_to_v30"):
        import_lerobot(copy, "panda", tmp_path / "out")


def test_another_robots_shapes_are_refused(exported, tmp_path):
    # panda's export (state 18 = 2 x 9 joints, action 8) is not an xArm6 (12 joints, action 7)
    with pytest.raises(LeRobotFormatError, match=r"shape \(18,\).*12 joints"):
        import_lerobot(exported / "panda", "xarm6", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_wrong_tcp_and_env_state_shapes(copy, tmp_path):
    _edit_info(copy, lambda i: i["features"]["observation.environment_state"].update(shape=[20]))
    with pytest.raises(LeRobotFormatError, match=r"E\*7.*--env-state-key none"):
        import_lerobot(copy, "panda", tmp_path / "out")
    _edit_info(copy, lambda i: i["features"]["observation.tcp_pose"].update(shape=[6]))
    with pytest.raises(LeRobotFormatError, match=r"shape \(6,\), expected \(7,\)"):
        import_lerobot(copy, "panda", tmp_path / "out", ImportOptions(env_state_key="none"))


def test_missing_tcp_pose_asks_for_a_column_or_a_urdf(copy, tmp_path):
    _edit_info(copy, lambda i: i["features"].pop("observation.tcp_pose"))
    with pytest.raises(LeRobotFormatError, match=r"--tcp-key KEY, or give --urdf FILE"):
        import_lerobot(copy, "panda", tmp_path / "out")
    with pytest.raises(LeRobotFormatError, match="no feature 'q'"):
        import_lerobot(copy, "panda", tmp_path / "out", ImportOptions(state_key="q"))


def test_cli_reports_the_error_and_exits_1(tmp_path, capsys):
    from motif_rl.cli import main

    code = main(["data", "import-lerobot", str(tmp_path), "--robot", "panda", "--out",
                 str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1 and err.startswith("error:") and "meta/info.json is missing" in err


def test_cli_round_trip_commands(syn_dir, tmp_path, capsys):
    from motif_rl.cli import main

    assert main(["data", "export-lerobot", str(syn_dir), "--out", str(tmp_path / "lr"),
                 "--robots", "xarm6"]) == 0  # fmt: skip
    assert "xarm6: 4 episodes" in capsys.readouterr().out
    assert not (tmp_path / "lr/panda").exists()
    assert main(["data", "import-lerobot", str(tmp_path / "lr/xarm6"), "--robot", "xarm6",
                 "--out", str(tmp_path / "back")]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "imported xarm6/PullCube (2), xarm6/PushCube (2)" in out
    assert "data.dataset_dir=" in out  # how to train on it
