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
    rc = main(["train", "tokenizer", "--recipe", "cpu", "--out", str(tmp_path / "run"), "--no-progress", f"data.dataset_dir={tmp_path / 'none'}"])
    assert rc == 1
    assert "does not exist" in capsys.readouterr().err
