"""The example robot plugin (examples/motif-robot-example), installed with `pip install -e` as a
user would, through the plain `motif-rl` CLI: `envs check --deep`, a 3-demo `demos generate`,
and a tiny `run` whose allocation has the new robot as a Few pair.

The package goes into a throw-away virtual environment inside tmp_path that sees the project's
packages (a ``.pth`` file adds the project venv's site-packages), so the project venv is never
modified and no other test sees the robot. ``python -m venv --system-site-packages`` would not
do: the project venv is itself a venv, so "system" would be the base interpreter's packages.
Creating the venv and installing take about 2 s (``--no-build-isolation --no-index``: the
project venv's setuptools builds it, offline). The robot registers through the package's
``motif_rl.robots`` entry point only: no ``$MOTIF_PLUGINS``, no ``--plugin``, no PYTHONPATH.
The example robot is a Panda, which ships in the ManiSkill wheel: no asset download.
"""

import importlib.util
import json
import os
import subprocess
import sys
import sysconfig
from importlib.metadata import entry_points
from pathlib import Path

import pytest

pytestmark = pytest.mark.sim

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "motif-robot-example"
ROBOT = "example_panda"


def _tiny_overrides() -> list[str]:
    """The recipe smoke tests' tiny model/training/run set (tests/recipes/conftest.py)."""
    spec = importlib.util.spec_from_file_location(
        "_recipes_conftest", REPO / "tests" / "recipes" / "conftest.py"
    )
    conf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conf)
    run = [w for w in conf.TINY_RUN if not w.startswith("run.eval_pairs=")]
    return conf.TINY_STAGES + run


@pytest.fixture(scope="module")
def plugin_venv(tmp_path_factory) -> Path:
    """A venv with the example installed (`pip install -e`); returns its `motif-rl` script."""
    venv = tmp_path_factory.mktemp("plugin-venv") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    purelib = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    project = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (Path(purelib) / "_motif_project_venv.pth").write_text(
        "".join(f"import site; site.addsitedir({p!r})\n" for p in project)
    )
    install = subprocess.run(
        [python, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation"]
        + ["--no-index", "-e", str(EXAMPLE)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert install.returncode == 0, install.stdout + install.stderr
    script = venv / "bin" / "motif-rl"  # the console script pip writes for motif-rl itself
    script.write_text(
        f"#!{python}\nimport sys\nfrom motif_rl.cli import main\nif __name__ == '__main__':\n"
        "    sys.exit(main())\n"
    )
    script.chmod(0o755)
    return script


@pytest.fixture(scope="module")
def motif_rl(plugin_venv, tmp_path_factory):
    """Runs the venv's `motif-rl WORDS...` in a scratch folder with its own MOTIF_HOME."""
    from motif_rl.paths import maniskill_asset_dir

    home = tmp_path_factory.mktemp("plugin-run")
    env = {k: v for k, v in os.environ.items() if k not in ("MOTIF_PLUGINS", "PYTHONPATH")}
    env.update(
        MOTIF_HOME=str(home / "home"),
        MOTIF_DATA_CACHE=str(home / "cache"),
        MS_ASSET_DIR=str(maniskill_asset_dir()),  # the provisioned robot descriptions
    )

    def run(*words: str) -> subprocess.CompletedProcess:
        done = subprocess.run(
            [str(plugin_venv), *words],
            capture_output=True,
            text=True,
            env=env,
            cwd=home,
            timeout=300,
        )
        assert done.returncode == 0, f"motif-rl {' '.join(words)}:\n{done.stdout}\n{done.stderr}"
        return done

    run.home = home
    return run


def test_the_robot_comes_from_the_entry_point_of_the_installed_package(plugin_venv):
    python = plugin_venv.parent / "python"
    code = (
        "from importlib.metadata import entry_points\n"
        "from motif_rl.embodiment import list_embodiments\n"
        "print([e.value for e in entry_points(group='motif_rl.robots')], list_embodiments())"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MOTIF_PLUGINS", "PYTHONPATH")}
    out = subprocess.run([python, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == (
        "['motif_robot_example'] ['panda', 'xarm6', 'widowxai', 'example_panda']"
    )
    # The project venv itself was not touched.
    assert not [e for e in entry_points(group="motif_rl.robots") if e.name == ROBOT]


def test_deep_check_then_three_demos_then_a_few_shot_run(motif_rl):
    out = motif_rl("envs", "check", "--deep", "--robots", ROBOT, "--tasks", "PushCube")
    assert f"{ROBOT}/PushCube" in out.stdout and "1/1 pairs OK" in out.stdout
    for row in ("tcp link", "tcp moves", "approach axis", "fingers close", "grasp command"):
        assert f"{row:<14} OK" in out.stdout, out.stdout
    assert "grip force     OK" in out.stdout, out.stdout

    demos = motif_rl.home / "demos"
    motif_rl("demos", "generate", "--robots", ROBOT, "--tasks", "PushCube", "--num", "3",
             "--out", str(demos))  # fmt: skip
    assert (demos / ROBOT / "PushCube.h5").exists()
    out = motif_rl("demos", "inspect", str(demos))
    assert "1 pairs readable, 0 problems" in out.stdout

    # The new robot as the Few pair (K = 1 of its 3 demos), the Panda as a Full pair: the run's
    # demos step generates the Panda's pair only (the new robot's demos are there).
    allocation = f"data.allocation={{{ROBOT}: {{PushCube: few}}, panda: {{PushCube: full}}}}"
    data = ["data.source=demos", f"data.dataset_dir={demos}", allocation, "data.shots=1",
            "data.full_demos=2", "data.val_fraction=0.5"]  # fmt: skip
    before = (demos / ROBOT / "PushCube.h5").stat().st_mtime_ns
    motif_rl("run", "--recipe", "quickstart", "--runs-dir", "runs", "--no-progress",
             *data, *_tiny_overrides(), f"run.eval_pairs={ROBOT}:PushCube")  # fmt: skip
    (run_dir,) = (motif_rl.home / "runs" / "quickstart").iterdir()
    results = json.loads((run_dir / "eval" / "results.json").read_text())
    assert set(results["pairs"]) == {f"{ROBOT}/PushCube"}
    assert results["pairs"][f"{ROBOT}/PushCube"]["few"] is True
    record = json.loads((run_dir / "run.json").read_text())
    assert set(record["steps"]) == {"demos", "tokenizer", "predictor", "policy", "eval"}
    assert (demos / "panda" / "PushCube.h5").exists()
    assert (demos / ROBOT / "PushCube.h5").stat().st_mtime_ns == before
    policy = motif_rl.home / record["steps"]["policy"]["output"]  # relative to the run's cwd
    manifest = json.loads((policy / "manifest.json").read_text())
    assert manifest["robot_table"] == ["panda", "xarm6", "widowxai", ROBOT]
