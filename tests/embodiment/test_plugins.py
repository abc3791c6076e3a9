"""Robot plugins (entry points, $MOTIF_PLUGINS, --plugin) and the robot table of checkpoints.

Each case runs in a fresh interpreter: a plugin registers robots for the rest of a process.
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

PLUGIN = """
import dataclasses
from motif_rl.embodiment import get_embodiment, register_embodiment
register_embodiment(dataclasses.replace(get_embodiment("panda"), name={name!r}))
"""


def write_plugin(root: Path, module: str, robot: str) -> None:
    (root / f"{module}.py").write_text(PLUGIN.format(name=robot))


def run_py(code: str, root: Path, **env) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if k != "MOTIF_PLUGINS"}
    full.update(PYTHONPATH=os.pathsep.join([str(root), str(REPO)]), **env)
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=full,
        cwd=root,
        timeout=120,
    )


LIST = "from motif_rl.embodiment import list_embodiments; print(list_embodiments())"


def test_entry_point_of_an_installed_package_registers_its_robot(tmp_path):
    write_plugin(tmp_path, "fakebot_pkg", "fakebot")
    dist = tmp_path / "fakebot_pkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fakebot-pkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[motif_rl.robots]\nfakebot = fakebot_pkg\n")
    out = run_py(LIST, tmp_path)
    assert out.returncode == 0, out.stderr
    assert "['panda', 'xarm6', 'widowxai', 'fakebot']" in out.stdout


def test_env_variable_names_plugins_in_order(tmp_path):
    write_plugin(tmp_path, "plug_a", "bot_a")
    write_plugin(tmp_path, "plug_b", "bot_b")
    out = run_py(LIST, tmp_path, MOTIF_PLUGINS="plug_b, plug_a")
    assert out.returncode == 0, out.stderr
    assert "['panda', 'xarm6', 'widowxai', 'bot_b', 'bot_a']" in out.stdout


def test_a_broken_plugin_is_named(tmp_path):
    (tmp_path / "broken_plug.py").write_text("raise RuntimeError('boom')\n")
    out = run_py(LIST, tmp_path, MOTIF_PLUGINS="broken_plug")
    assert out.returncode != 0
    assert "robot plugin 'broken_plug' ($MOTIF_PLUGINS) failed to import" in out.stderr
    assert "boom" in out.stderr


def test_cli_plugin_option_reaches_the_command_and_spawned_workers(tmp_path):
    """`motif-rl --plugin M` loads M before the command and exports it to child processes."""
    write_plugin(tmp_path, "plug_cli", "clibot")
    out = run_py(
        """
        import multiprocessing as mp, os, sys
        from concurrent.futures import ProcessPoolExecutor
        from motif_rl.cli import main
        from motif_rl.embodiment import list_embodiments
        code = main(["--plugin", "plug_cli", "assets", "--robots", "clibot"])
        print("exit", code, "env", os.environ["MOTIF_PLUGINS"])
        with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
            print("worker", pool.submit(list_embodiments).result())
        """,
        tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert "[assets] clibot" in out.stdout
    assert "exit 0 env plug_cli" in out.stdout
    assert "worker ['panda', 'xarm6', 'widowxai', 'clibot']" in out.stdout


def test_cli_unknown_plugin_exits_2(tmp_path):
    out = run_py(
        "import sys; from motif_rl.cli import main; "
        "sys.exit(main(['--plugin', 'no_such_plugin', 'assets']))",
        tmp_path,
    )
    assert out.returncode == 2
    assert "robot plugin 'no_such_plugin' (--plugin) failed to import" in out.stderr


SAVE = """
import torch
from motif_rl.checkpoint import save_checkpoint
save_checkpoint({path!r}, config={{}}, model_state={{"w": torch.zeros(1)}}, normalization={{}},
                manifest={{"stage": "test"}})
"""
ROWS = """
from motif_rl.checkpoint import CheckpointError, load_checkpoint
from motif_rl.embodiment import list_embodiments
try:
    print("rows", load_checkpoint({path!r}).robot_rows(), list_embodiments())
except CheckpointError as err:
    print("refused", err)
"""


def test_checkpoint_maps_robots_by_name_across_registration_orders(tmp_path):
    write_plugin(tmp_path, "plug_a", "bot_a")
    write_plugin(tmp_path, "plug_b", "bot_b")
    ck = str(tmp_path / "ck")
    saved = run_py(SAVE.format(path=ck), tmp_path, MOTIF_PLUGINS="plug_a,plug_b")
    assert saved.returncode == 0, saved.stderr
    table = json.loads((tmp_path / "ck" / "manifest.json").read_text())["robot_table"]
    assert table == ["panda", "xarm6", "widowxai", "bot_a", "bot_b"]
    # Another process registers the plugins the other way round: ids differ, names map.
    swapped = run_py(ROWS.format(path=ck), tmp_path, MOTIF_PLUGINS="plug_b,plug_a")
    assert swapped.returncode == 0, swapped.stderr
    assert "rows [0, 1, 2, 4, 3] ['panda', 'xarm6', 'widowxai', 'bot_b', 'bot_a']" in (
        swapped.stdout
    )
    # Without the plugins the checkpoint is refused, naming the missing robots and the fix.
    bare = run_py(ROWS.format(path=ck), tmp_path)
    assert "refused" in bare.stdout and "bot_a, bot_b" in bare.stdout
    assert "--plugin" in bare.stdout


@pytest.fixture
def legacy_ckpt(tmp_path):
    import torch

    from motif_rl.checkpoint import MANIFEST_FILE, save_checkpoint

    path = save_checkpoint(
        tmp_path / "old",
        config={},
        model_state={"w": torch.zeros(1)},
        normalization={},
        manifest={"stage": "test"},
    )
    manifest = json.loads((path / MANIFEST_FILE).read_text())
    del manifest["robot_table"]
    (path / MANIFEST_FILE).write_text(json.dumps(manifest))
    return path


def test_checkpoint_without_a_table_uses_this_process_order_and_says_so_once(legacy_ckpt, capsys):
    from motif_rl.checkpoint import load_checkpoint

    ckpt = load_checkpoint(legacy_ckpt)
    assert ckpt.robot_rows() == [0, 1, 2]
    assert ckpt.robot_table == ["panda", "xarm6", "widowxai"]
    assert capsys.readouterr().out.count("has no robot table") == 1
