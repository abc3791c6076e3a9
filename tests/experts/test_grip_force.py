"""`envs check --deep`'s grip force row: drive load against the force limit, wrist drift."""

from types import SimpleNamespace

import pytest
import torch

from motif_rl.experts.grip_force import drive_load


def _joint(stiffness, limit, target, q, damping=0.0, qvel=0.0):
    t = lambda v: torch.tensor([v])  # noqa: E731
    return SimpleNamespace(
        stiffness=t(stiffness),
        force_limit=t(limit),
        drive_target=t(target),
        qpos=t(q),
        damping=t(damping),
        qvel=t(qvel),
    )


def test_drive_load_is_the_pd_demand_over_the_force_limit_of_driven_joints():
    arm = _joint(1e4, 1.0, 1.0, 0.0)  # an arm joint: not counted
    jaw = _joint(1000.0, 100.0, 0.0, 0.02, damping=100.0, qvel=-0.1)  # |-20 + 10| / 100
    passive = _joint(0.0, 1e10, 0.0, 0.5)  # a mimic joint without a drive
    agent = SimpleNamespace(robot=SimpleNamespace(active_joints=[arm, jaw, passive]))
    assert drive_load(agent, num_arm_joints=1) == pytest.approx(0.1)
    saturated = _joint(1e5, 0.1, 0.8, 0.47)
    agent.robot.active_joints = [arm, saturated]
    assert drive_load(agent, num_arm_joints=1) > 1


@pytest.mark.sim
@pytest.mark.parametrize(("robot", "warn"), [("panda", False), ("xarm6", True)])
def test_grip_force_on_a_real_grasp(robot, warn):
    """Panda's fingers squeeze well inside their limit; the xArm6's Robotiq saturates its drive
    by design (a warning, not a failure: its wrist holds)."""
    from motif_rl.envs import make_maniskill_env
    from motif_rl.experts.grip_force import check_grip_force
    from motif_rl.experts.planner import EmbodimentPlanner

    env = make_maniskill_env(robot, "PickCube")
    try:
        env.reset(seed=0)
        row = check_grip_force(env, EmbodimentPlanner(env, stop_on_success=False))
    finally:
        env.close()
    assert row.name == "grip force" and row.ok, row.detail
    assert row.warning is warn and ("saturated" in row.detail) is warn, row.detail
    assert "grasp " in row.detail and "closed " in row.detail and "wrist drift" in row.detail
