import pytest

from motif_rl.cli import main


@pytest.mark.sim
def test_envs_check_prints_one_ok_row_per_pair(capsys):
    assert (
        main(
            [
                "envs",
                "check",
                "--robots",
                "widowxai",
                "--tasks",
                "PushCube,PickCube",
                "--steps",
                "5",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "widowxai/PushCube" in out and "widowxai/PickCube" in out
    assert out.count(" OK ") == 2 and "2/2 pairs OK" in out


def test_envs_check_unknown_names_exit_nonzero(capsys):
    assert main(["envs", "check", "--robots", "ur5"]) == 2
    assert "registered robots" in capsys.readouterr().err
    assert main(["envs", "check", "--tasks", "Fly"]) == 2
    assert "available tasks" in capsys.readouterr().err


def test_envs_check_failing_pair_exits_nonzero(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("MS_ASSET_DIR", str(tmp_path))  # no robot assets there
    assert main(["envs", "check", "--robots", "xarm6", "--tasks", "PushCube", "--steps", "1"]) == 1
    assert "FAIL" in capsys.readouterr().out


def test_assets_command_reports_each_robot(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("MS_ASSET_DIR", str(tmp_path / "ms"))
    src = tmp_path / "src" / "robots" / "xarm6"
    src.mkdir(parents=True)
    (src / "xarm6_robotiq.urdf").write_text("<robot/>")
    assert main(["assets", "--robots", "xarm6", "--source", str(tmp_path / "src")]) == 0
    assert (
        "xarm6" in capsys.readouterr().out
        and (tmp_path / "ms/data/robots/xarm6/xarm6_robotiq.urdf").exists()
    )
    assert main(["assets", "--robots", "widowxai", "--source", str(tmp_path / "src")]) == 1
    assert "widowxai" in capsys.readouterr().err


def test_unknown_option_is_an_error():
    with pytest.raises(SystemExit):
        main(["envs", "check", "--bogus"])
