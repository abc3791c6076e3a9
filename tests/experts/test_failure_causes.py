"""Experts say why they fail: the measured cause at the end, the grasp command, the contract."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from motif_rl.embodiment import get_embodiment
from motif_rl.experts import end_state_reason


def _actor(p):
    return SimpleNamespace(pose=SimpleNamespace(sp=SimpleNamespace(p=np.asarray(p))))


def _env(entities, positions, tcp, **attrs):
    env = SimpleNamespace(
        pair_spec=SimpleNamespace(entities=entities),
        agent=SimpleNamespace(tcp=_actor(tcp)),
        **attrs,
    )
    for name, p in zip(entities, positions):
        setattr(env, name, _actor(p))
    return env


def test_object_off_goal_names_the_distances():
    env = _env(("obj", "goal_region"), [(0.1, 0.0, 0.02), (0.16, 0.08, 0.0)], (0.0, 0, 0.1))
    env.goal_radius = 0.05
    reason = end_state_reason(env, {"success": torch.tensor([False])})
    assert reason.startswith("object off-goal at the end [")
    assert "obj 0.100 m (xy) / 0.020 m (z) from goal_region" in reason
    assert "goal_radius 0.050 m" in reason


def test_a_false_grasp_flag_is_a_slipped_grasp():
    env = _env(("cube", "goal_site"), [(0.0, 0.0, 0.02), (0.0, 0.0, 0.2)], (0.0, 0.0, 0.25))
    info = {"is_grasped": torch.tensor([False]), "is_obj_placed": torch.tensor([False])}
    reason = end_state_reason(env, info)
    assert reason.startswith("grasp slipped [is_grasped=False; is_obj_placed=False; TCP 0.230 m")


def test_single_entity_task_lists_its_false_flags():
    env = _env(("peg",), [(0.0, 0.0, 0.02)], (0.0, 0.0, 0.3))
    reason = end_state_reason(env, {"is_peg_upright": torch.tensor([False])})
    assert reason.split(" [")[0] == "task not solved at the end"
    assert "is_peg_upright=False" in reason


def test_grasp_command_is_a_spec_value():
    panda = get_embodiment("panda")
    assert panda.grasp_command == pytest.approx(-1.0 + 0.2 * 2.0)  # the default fraction
    jaw = dataclasses.replace(panda, name="jaw", gripper_grasp=-0.9)
    assert jaw.grasp_command == -0.9
    with pytest.raises(ValueError, match="gripper_grasp=2.0 must lie between"):
        dataclasses.replace(panda, name="jaw", gripper_grasp=2.0)
    with pytest.raises(ValueError, match="unit quaternion"):
        dataclasses.replace(panda, name="turned", base_orientation=(1.0, 1.0, 0.0, 0.0))


@pytest.mark.sim
def test_deep_check_passes_the_panda_contract():
    from motif_rl.experts.contract import check_agent_contract

    rows = {r.name: r for r in check_agent_contract("panda")}
    assert set(rows) == {
        "tcp link",
        "tcp moves",
        "approach axis",
        "fingers close",
        "grasp command",
        "workspace",
        "grip force",
    }
    assert all(r.ok for r in rows.values()), rows


@pytest.mark.sim
def test_deep_check_catches_a_wrong_approach_axis():
    import motif_rl.embodiment.registry as reg
    from motif_rl.experts.contract import check_agent_contract

    wrong = dataclasses.replace(get_embodiment("panda"), approach_axis="x")

    saved = reg._REGISTRY["panda"]
    reg._REGISTRY["panda"] = wrong
    try:
        rows = {r.name: r for r in check_agent_contract("panda")}
    finally:
        reg._REGISTRY["panda"] = saved
    assert not rows["approach axis"].ok and "largest: +z" in rows["approach axis"].detail
