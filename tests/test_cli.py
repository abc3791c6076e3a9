from pathlib import Path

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


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "motif-robot-example" / "src"


def _motif_rl(*words, cwd):
    """The plain `motif-rl` CLI in a fresh process that sees the example plugin on its path (it
    is not installed into the project's venv: its robot would join every test's registry)."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "MOTIF_PLUGINS"}
    env["PYTHONPATH"] = str(EXAMPLE)
    return subprocess.run(
        [sys.executable, "-m", "motif_rl.cli", *words],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


def test_envs_check_says_what_ok_does_not_mean(capsys, monkeypatch):
    import motif_rl.envs.check as check

    monkeypatch.setattr(check, "check_pair", lambda r, t, **kw: check.PairCheck(r, t, True, 8))
    assert main(["envs", "check", "--robots", "panda", "--tasks", "PushCube"]) == 0
    out = capsys.readouterr().out
    assert "1/1 pairs OK" in out and "does not mean experts can use the robot" in out
    assert "envs check --deep" in out and "demos generate --robots NAME --num 3" in out


@pytest.mark.sim
def test_example_plugin_robot_through_the_plain_cli(tmp_path):
    """--plugin: envs check --deep, a 3-demo generate and inspect of the new robot's data."""
    plug = ("--plugin", "motif_robot_example")
    out = _motif_rl(
        *plug, "envs", "check", "--deep", "--robots", "example_panda", "--tasks", "PushCube",
        "--steps", "2", cwd=tmp_path,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    assert "example_panda/PushCube" in out.stdout and "1/1 pairs OK" in out.stdout
    assert "approach axis  OK" in out.stdout and "fingers close  OK" in out.stdout
    demos = tmp_path / "demos"
    out = _motif_rl(
        *plug, "demos", "generate", "--robots", "example_panda", "--tasks", "PushCube",
        "--num", "3", "--out", str(demos), cwd=tmp_path,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    assert (demos / "example_panda" / "PushCube.h5").exists()
    out = _motif_rl(*plug, "demos", "inspect", str(demos), cwd=tmp_path)
    assert out.returncode == 0 and "1 pairs readable, 0 problems" in out.stdout
    bare = _motif_rl("demos", "inspect", str(demos), cwd=tmp_path)  # without the plugin
    assert "unknown robot 'example_panda'" in bare.stdout + bare.stderr
    assert "--plugin" in bare.stdout + bare.stderr
