from motif_rl.cli import main


def test_residual_command_rejects_bad_input_with_a_message(capsys, tmp_path):
    assert main(["residual", "--policy", "hold", "--robot", "widowxai", "--task", "StackCube", "--algo", "td3"]) == 1
    assert "unknown algorithm algo='td3'" in capsys.readouterr().err
    assert main(["residual", "--policy", "hold", "--robot", "widowxai", "--task", "StackCube", "alpha=0"]) == 1
    assert "alpha must be > 0" in capsys.readouterr().err
    assert main(["residual", "--policy", str(tmp_path / "nope"), "--robot", "widowxai", "--task", "StackCube"]) == 1
    assert "not a checkpoint directory" in capsys.readouterr().err
    assert main(["residual", "--policy", "hold", "--robot", "widowxai", "--task", "Juggle"]) == 1
    assert "unknown task 'Juggle'" in capsys.readouterr().err
    assert main(["residual", "--policy", "hold", "--robot", "widowxai", "--task", "StackCube", "--out", str(tmp_path), "--resume"]) == 1
    assert "nothing to resume" in capsys.readouterr().err
