import shutil
from pathlib import Path

import pytest

from motif_rl.envs.spec import (
    MAX_TASK_ENTITIES,
    all_pairs,
    env_spec_dir,
    list_tasks,
    load_pair_spec,
)

PAPER_TASKS = ["PushCube", "PlaceSphere", "PullCube", "LiftPegUpright", "PickCube", "StackCube"]


def test_paper_tasks_in_table_order():
    assert list_tasks() == PAPER_TASKS
    assert len(all_pairs()) == 18


@pytest.mark.parametrize(("robot", "task"), all_pairs())
def test_every_pair_spec_loads(robot, task):
    spec = load_pair_spec(robot, task)
    assert (
        spec.instruction and spec.max_episode_steps >= 150
    )  # motion-planned demos take 60-230 steps
    assert 1 <= len(spec.entities) <= MAX_TASK_ENTITIES
    assert spec.gym_id == f"Motif-{task}-{robot}-v1"


def test_widowxai_layouts_move_towards_its_base():
    assert load_pair_spec("panda", "PushCube").layout.is_identity
    assert (
        load_pair_spec("widowxai", "PushCube").layout.center[0]
        < load_pair_spec("widowxai", "PullCube").layout.center[0]
        < 0
    )


def test_unknown_task_lists_valid_names():
    with pytest.raises(KeyError, match="PushCube, PlaceSphere"):
        load_pair_spec("panda", "OpenDoor")


def test_unknown_robot_lists_valid_names():
    with pytest.raises(KeyError, match="registered robots"):
        load_pair_spec("ur5", "PushCube")


@pytest.fixture
def spec_copy(tmp_path: Path) -> Path:
    shutil.copytree(env_spec_dir(), tmp_path / "envs")
    return tmp_path / "envs"


def test_unknown_yaml_key_is_rejected(spec_copy: Path):
    path = spec_copy / "tasks" / "PushCube.yaml"
    path.write_text(path.read_text() + "spawn_regoin: 1\n")
    with pytest.raises(ValueError, match="unknown keys.*spawn_regoin"):
        load_pair_spec("panda", "PushCube", spec_dir=spec_copy)


def test_missing_robot_env_spec_names_the_file(spec_copy: Path):
    (spec_copy / "robots" / "xarm6.yaml").unlink()
    with pytest.raises(FileNotFoundError, match="xarm6.yaml"):
        load_pair_spec("xarm6", "PushCube", spec_dir=spec_copy)


def test_bad_layout_is_rejected(spec_copy: Path):
    path = spec_copy / "robots" / "panda.yaml"
    path.write_text(path.read_text().replace("scale: 1.0", "scale: -1.0"))
    with pytest.raises(ValueError, match="layout.scale"):
        load_pair_spec("panda", "PushCube", spec_dir=spec_copy)


def test_per_robot_override_beats_robot_default(spec_copy: Path):
    spec = load_pair_spec("widowxai", "PushCube", spec_dir=spec_copy)
    assert spec.layout.center == (
        -0.3,
        0.0,
    )  # envs/tasks/PushCube.yaml, not envs/robots/widowxai.yaml


def test_overlay_folders_layer_on_top_of_the_library(tmp_path: Path, monkeypatch):
    """$MOTIF_ENV_SPECS adds single keys; it no longer replaces the library's folder."""
    over = tmp_path / "over"
    (over / "tasks").mkdir(parents=True)
    (over / "tasks" / "PushCube.yaml").write_text(
        "robots:\n  panda:\n    layout: {center: [0.05, 0.0], scale: 0.9}\n"
    )
    monkeypatch.setenv("MOTIF_ENV_SPECS", str(over))
    spec = load_pair_spec("panda", "PushCube")
    assert spec.layout.center == (0.05, 0.0) and spec.layout.scale == 0.9
    assert spec.instruction == "push the cube to the goal region"  # the library's task file
    assert load_pair_spec("widowxai", "PushCube").layout.center == (-0.3, 0.0)  # untouched
    assert list_tasks() == PAPER_TASKS


def test_a_plugin_robot_ships_its_own_specs(tmp_path: Path):
    """EmbodimentSpec(env_dir=...) brings robots/<name>.yaml and per-task overrides."""
    import os
    import subprocess
    import sys

    own = tmp_path / "specs"
    (own / "robots").mkdir(parents=True)
    (own / "tasks").mkdir()
    (own / "robots" / "specbot.yaml").write_text(
        "robot: specbot\nlayout: {center: [-0.1, 0.0], scale: 0.8}\n"
    )
    (own / "tasks" / "PickCube.yaml").write_text(
        "robots:\n  specbot:\n    layout: {center: [-0.2, 0.0], scale: 0.7}\n"
    )
    (tmp_path / "specbot_plugin.py").write_text(
        "import dataclasses\n"
        "from motif_rl.embodiment import get_embodiment, register_embodiment\n"
        "register_embodiment(dataclasses.replace(get_embodiment('panda'), name='specbot', "
        f"env_dir={str(own)!r}))\n"
    )
    code = (
        "from motif_rl.envs.spec import load_pair_spec\n"
        "print(load_pair_spec('specbot', 'PushCube').layout)\n"
        "print(load_pair_spec('specbot', 'PickCube').layout)\n"
        "print(load_pair_spec('panda', 'PickCube').layout)\n"
    )
    env = dict(os.environ, MOTIF_PLUGINS="specbot_plugin", PYTHONPATH=str(tmp_path))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "Layout(center=(-0.1, 0.0), scale=0.8)"  # its robot file
    assert lines[1] == "Layout(center=(-0.2, 0.0), scale=0.7)"  # its per-task override
    assert lines[2] == "Layout(center=(0.0, 0.0), scale=1.0)"  # other robots unchanged


def test_builtin_robots_set_no_expert_options():
    """The pushing experts derive the push height from the fingers for the built-in robots."""
    assert all(load_pair_spec(r, t).expert == {} for r, t in all_pairs())


def test_expert_push_height_from_the_robot_file_and_a_task_override(spec_copy: Path):
    robot = spec_copy / "robots" / "panda.yaml"
    robot.write_text(robot.read_text() + "expert: {push_height: 0.03}\n")
    assert load_pair_spec("panda", "PushCube", spec_dir=spec_copy).expert == {"push_height": 0.03}
    task = spec_copy / "tasks" / "PullCube.yaml"
    task.write_text(task.read_text() + "  panda:\n    expert: {push_height: null}\n")
    assert load_pair_spec("panda", "PullCube", spec_dir=spec_copy).expert == {}  # derived again


@pytest.mark.parametrize(
    ("line", "match"),
    [
        ("expert: {push_height: 2}", "push_height=2 must be a height in metres"),
        ("expert: {push_height: high}", "push_height='high'"),
        ("expert: {push_hieght: 0.03}", "expert has unknown keys.*push_hieght"),
        ("expert: 0.03", "'expert' must be a mapping"),
    ],
)
def test_bad_expert_options_are_rejected(spec_copy: Path, line, match):
    robot = spec_copy / "robots" / "panda.yaml"
    robot.write_text(robot.read_text() + line + "\n")
    with pytest.raises(ValueError, match=match):
        load_pair_spec("panda", "PushCube", spec_dir=spec_copy)
