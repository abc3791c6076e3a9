from motif_rl.cli import main


def test_residual_command_rejects_bad_input_with_a_message(capsys, tmp_path):
    assert (
        main(
            [
                "residual",
                "--policy",
                "hold",
                "--robot",
                "widowxai",
                "--task",
                "StackCube",
                "--algo",
                "td3",
            ]
        )
        == 1
    )
    assert "unknown algorithm algo='td3'" in capsys.readouterr().err
    assert (
        main(
            [
                "residual",
                "--policy",
                "hold",
                "--robot",
                "widowxai",
                "--task",
                "StackCube",
                "alpha=0",
            ]
        )
        == 1
    )
    assert "alpha must be > 0" in capsys.readouterr().err
    assert (
        main(
            [
                "residual",
                "--policy",
                str(tmp_path / "nope"),
                "--robot",
                "widowxai",
                "--task",
                "StackCube",
            ]
        )
        == 1
    )
    assert "not a checkpoint directory" in capsys.readouterr().err
    assert main(["residual", "--policy", "hold", "--robot", "widowxai", "--task", "Juggle"]) == 1
    assert "unknown task 'Juggle'" in capsys.readouterr().err
    assert (
        main(
            [
                "residual",
                "--policy",
                "hold",
                "--robot",
                "widowxai",
                "--task",
                "StackCube",
                "--out",
                str(tmp_path),
                "--resume",
            ]
        )
        == 1
    )
    assert "nothing to resume" in capsys.readouterr().err


def test_residual_command_refuses_the_gpu_sim_without_cuda(capsys):
    import pytest
    import torch

    if torch.cuda.is_available():
        pytest.skip("CUDA is here: num_envs > 1 is accepted")
    assert (
        main(
            [
                "residual",
                "--policy",
                "hold",
                "--robot",
                "widowxai",
                "--task",
                "StackCube",
                "num_envs=256",
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert (
        "num_envs=256 runs ManiSkill's GPU-parallel sim (physx_cuda), which needs CUDA" in err
        and err.count("\n") == 1
    )
