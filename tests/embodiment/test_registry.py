import dataclasses

import pytest

from motif_rl.embodiment import (
    get_embodiment,
    list_embodiments,
    register_embodiment,
    robot_index,
)


def test_paper_robots_are_registered_in_table_order():
    assert list_embodiments()[:3] == ["panda", "xarm6", "widowxai"]
    assert [robot_index(r) for r in ("panda", "xarm6", "widowxai")] == [0, 1, 2]


@pytest.mark.parametrize(
    ("name", "action_dim", "proprio_dim"), [("panda", 8, 18), ("xarm6", 7, 24), ("widowxai", 7, 16)]
)
def test_action_and_proprio_dims_differ_per_robot(name, action_dim, proprio_dim):
    spec = get_embodiment(name)
    assert spec.action_dim == action_dim
    assert spec.proprio_dim == proprio_dim
    assert spec.control_mode == "pd_joint_pos"
    assert spec.workspace_scale > 0


def test_unknown_robot_lists_valid_names():
    with pytest.raises(KeyError, match="panda, xarm6, widowxai"):
        get_embodiment("ur5")


def test_duplicate_registration_is_an_error():
    with pytest.raises(ValueError, match="already registered"):
        register_embodiment(get_embodiment("panda"))


def test_specs_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        get_embodiment("panda").action_dim = 3


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"action_dim": 5}, "num_arm_joints"),
        ({"rest_qpos": (0.0,)}, "rest_qpos"),
        ({"approach_axis": "w"}, "approach_axis"),
        ({"gripper_closed": 1.0}, "gripper_open"),
        ({"workspace_low": (1.0, 0.0, 0.0)}, "workspace_low"),
        ({"name": "bad name"}, "alphanumeric"),
    ],
)
def test_spec_validation(change, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(get_embodiment("panda"), **change)
