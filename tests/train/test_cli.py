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


def test_a_second_training_into_one_out_is_refused_naming_the_holder(tmp_path, capsys):
    """Another process trains into --out (it holds out/.lock): this one exits 1 at once, before
    reading any data, instead of both writing one folder."""
    import socket
    import subprocess
    import sys

    out = tmp_path / "run"
    out.mkdir()
    code = (
        "import fcntl, json, os, socket, time\n"
        f"fh = open({str(out / '.lock')!r}, 'a+'); fcntl.flock(fh, fcntl.LOCK_EX)\n"
        "fh.write(json.dumps({'pid': os.getpid(), 'host': socket.gethostname(), "
        "'what': 'train tokenizer', 'since': 'now'})); fh.flush()\n"
        "print('held', flush=True); time.sleep(60)\n"
    )
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        rc = main(["train", "tokenizer", "--recipe", "cpu", "--out", str(out), "--no-progress"])
    finally:
        holder.kill()
        holder.wait()
    err = capsys.readouterr().err
    assert rc == 1 and f"is in use: pid {holder.pid} on {socket.gethostname()}" in err
    assert sorted(p.name for p in out.iterdir()) == [".lock"]  # nothing written


def test_overrides_may_follow_later_options():
    from motif_rl.cli import build_parser
    from motif_rl.config.overrides import parse_args_with_overrides

    args = parse_args_with_overrides(
        build_parser(),
        [
            "train",
            "tokenizer",
            "--recipe",
            "cpu",
            "a.b=1",
            "--no-progress",
            "tokenizer.train.lr=5e-3",
        ],
    )
    assert args.overrides == ["a.b=1", "tokenizer.train.lr=5e-3"] and args.no_progress
    import pytest

    with pytest.raises(SystemExit):
        parse_args_with_overrides(
            build_parser(), ["train", "tokenizer", "--recipe", "cpu", "--bogus"]
        )
