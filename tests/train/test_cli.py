from motif_rl.cli import main


def test_later_stages_are_wired_in(capsys):
    assert main(["train", "predictor", "--recipe", "no-such-recipe"]) == 2
    assert "no recipe named" in capsys.readouterr().err
    assert main(["train", "policy", "--recipe", "no-such-recipe", "--predictor", "x"]) == 2
    assert "no recipe named" in capsys.readouterr().err


def test_bad_recipe_and_override_exit_2(capsys):
    assert main(["train", "tokenizer", "--recipe", "no-such-recipe"]) == 2
    assert "no recipe named" in capsys.readouterr().err
    assert main(["train", "tokenizer", "--recipe", "cpu", "tokenizer.model.d_model=big"]) == 2
    assert "expects an integer" in capsys.readouterr().err


def test_missing_dataset_dir_is_a_clear_error(tmp_path, capsys):
    rc = main(
        [
            "train",
            "tokenizer",
            "--recipe",
            "cpu",
            "--out",
            str(tmp_path / "run"),
            "--no-progress",
            f"data.dataset_dir={tmp_path / 'none'}",
        ]
    )
    assert rc == 1
    assert "does not exist" in capsys.readouterr().err


def test_every_train_command_maps_bad_input_to_its_exit_code(tmp_path, capsys):
    """The shared handler (motif_rl.train.command): bad recipe -> 2, a missing input checkpoint
    -> 1."""
    assert main(["train", "baseline-dp", "--recipe", "no-such-recipe"]) == 2
    assert "no recipe named" in capsys.readouterr().err
    assert (
        main(
            [
                "train",
                "policy",
                "--recipe",
                "cpu",
                "--predictor",
                str(tmp_path / "missing"),
                "--out",
                str(tmp_path / "p"),
                "--no-progress",
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "missing" in err
    assert (
        main(
            [
                "train",
                "predictor",
                "--recipe",
                "cpu",
                "--tokenizer",
                str(tmp_path / "missing"),
                "--out",
                str(tmp_path / "q"),
                "--no-progress",
                "data.source=synthetic",
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "missing" in err
    assert not (tmp_path / "p").exists() or not any((tmp_path / "p").rglob("model.safetensors"))


def test_train_command_relaunch_words_keep_the_stage_options(monkeypatch):
    """--nproc N re-runs the same command under torchrun: the words must reproduce every option."""
    import argparse

    from motif_rl.train import command

    seen = {}
    monkeypatch.setattr(command, "should_relaunch", lambda n: n == 2)
    monkeypatch.setattr(command, "relaunch", lambda n, words: seen.setdefault("words", words) and 0)
    p = argparse.ArgumentParser()
    command.add_stage_arguments(
        p, "runs/x", "a=1", extra=lambda q: q.add_argument("--predictor", required=True)
    )
    args = p.parse_args(
        ["--recipe", "cpu", "--predictor", "P", "--resume", "--nproc", "2", "policy.train.epochs=2"]
    )
    assert (
        command.run_stage_command(
            args, "policy", lambda: None, lambda _: None, extra_options=("predictor",)
        )
        == 0
    )
    assert seen["words"] == [
        "train",
        "policy",
        "--recipe",
        "cpu",
        "--predictor",
        "P",
        "--resume",
        "policy.train.epochs=2",
    ]
