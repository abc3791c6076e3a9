"""motif_rl.quiet: the known third-party noise is dropped, nothing else."""

import logging


def test_the_filter_drops_only_the_known_message():
    from motif_rl.quiet import _DropKnownNoise

    f = _DropKnownNoise()
    rec = logging.LogRecord("mani_skill ", logging.WARNING, "", 0, "%s", ("x",), None)
    assert f.filter(rec)
    rec.args = ("No initial pose set for actor builder of goal_region",)
    assert not f.filter(rec)


def test_loading_demonstrations_logs_no_storage_info(tmp_path, caplog):
    from motif_rl.data.buffer import load_demonstrations
    from motif_rl.data.synthetic import write_synthetic_dataset

    d = write_synthetic_dataset(
        tmp_path / "d",
        robots=["panda"],
        tasks=["PushCube"],
        episodes_per_pair=2,
        min_steps=5,
        max_steps=8,
    )
    torchrl_logger = logging.getLogger("torchrl")
    seen = []
    handler = logging.Handler()
    handler.emit = lambda record: seen.append(record.getMessage())
    torchrl_logger.addHandler(handler)
    try:
        load_demonstrations(d, cache_root=tmp_path / "cache", progress=False)
    finally:
        torchrl_logger.removeHandler(handler)
    assert not [m for m in seen if "Initialized LazyMemmapStorage" in m]


def _run_isolated(env_extra: dict) -> str:
    """A fresh interpreter: install the filters, log the known messages, print what got through."""
    import os
    import subprocess
    import sys

    code = (
        "import logging, sys, warnings\n"
        "from motif_rl.quiet import quiet_third_party\n"
        "quiet_third_party()\n"
        "log = logging.getLogger('mani_skill ')\n"
        "log.addHandler(logging.StreamHandler(sys.stdout))\n"
        "log.warning('No initial pose set for actor builder of goal_region')\n"
        "log.warning('something else')\n"
        'warnings.warn("Box low\'s precision lowered by casting to float32", UserWarning)\n'
        "print('filters', len(log.filters))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "MOTIF_VERBOSE"}
    env.update(env_extra)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return out.stdout + out.stderr


def test_verbose_env_turns_the_filters_off():
    quiet = _run_isolated({})
    assert "No initial pose" not in quiet and "precision lowered" not in quiet
    assert "something else" in quiet and "filters 1" in quiet
    loud = _run_isolated({"MOTIF_VERBOSE": "1"})
    assert "No initial pose" in loud and "precision lowered" in loud
    assert "something else" in loud and "filters 0" in loud
    assert "No initial pose" not in _run_isolated({"MOTIF_VERBOSE": "0"})


def test_the_verbose_flag_sets_the_env_for_worker_processes(monkeypatch, capsys):
    import os

    from motif_rl.cli import leading_options, main
    from motif_rl.quiet import VERBOSE_ENV, verbose

    monkeypatch.setenv(VERBOSE_ENV, "0")  # restored after the test
    assert not verbose()
    assert main(["envs", "check", "--robots", "ur5"]) == 2  # a command that stops at once
    assert os.environ[VERBOSE_ENV] == "0"
    assert main(["--verbose", "envs", "check", "--robots", "ur5"]) == 2
    assert os.environ[VERBOSE_ENV] == "1" and verbose()
    assert leading_options(["--plugin", "m", "--verbose", "run", "--verbose"]) == [
        "--plugin",
        "m",
        "--verbose",
    ]
