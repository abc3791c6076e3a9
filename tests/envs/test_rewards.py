"""Upstream rewards made embodiment-agnostic (motif_rl.envs.variants.REWARD_FIXES)."""

import contextlib

import pytest
import torch

from motif_rl.envs import make_maniskill_env

pytestmark = pytest.mark.sim


@contextlib.contextmanager
def reset_env(robot: str, task: str, seed: int):
    """The unwrapped ManiSkill env of one pair after ``reset(seed)``; closed afterwards."""
    env = make_maniskill_env(robot, task)
    try:
        env.reset(seed=seed)
        yield env.unwrapped
    finally:
        env.close()


@pytest.mark.parametrize("robot", ["panda", "xarm6", "widowxai"])
def test_stack_cube_reward_is_finite_when_cube_a_sits_on_b_grasped(robot):
    # Upstream divides by the last joint's upper limit, 0 on the xArm6: -inf / nan there.
    with reset_env(robot, "StackCube", 0) as u:
        info = u.evaluate()
        info["is_cubeA_grasped"][:] = True
        info["is_cubeA_on_cubeB"][:] = True
        info["success"][:] = False
        reward = u.compute_dense_reward(None, None, info)
        assert torch.isfinite(reward).all(), reward
        # 6 + (openness + static) / 2 with both terms in [0, 1]; the gripper is open at rest.
        assert ((reward >= 6.0) & (reward <= 7.0)).all(), reward
        openness = u._gripper_openness()
        assert ((openness > 0.5) & (openness <= 1.0 + 1e-6)).all(), openness


def test_stack_cube_openness_matches_upstream_on_panda():
    with reset_env("panda", "StackCube", 1) as u:
        upstream = torch.sum(u.agent.robot.get_qpos()[:, -2:], axis=1) / (
            u.agent.robot.get_qlimits()[0, -1, 1] * 2
        )
        torch.testing.assert_close(u._gripper_openness(), upstream)


@pytest.mark.parametrize("robot", ["panda", "xarm6", "widowxai"])
def test_place_sphere_reward_is_finite_when_the_sphere_sits_on_the_bin_grasped(robot):
    # Upstream divides by the last joint's upper limit, 0 on the xArm6: an xarm6/PlaceSphere
    # evaluation crashed on the -inf return.
    with reset_env(robot, "PlaceSphere", 0) as u:
        info = u.evaluate()
        info["is_obj_grasped"][:] = True
        info["is_obj_on_bin"][:] = True
        info["success"][:] = False
        reward = u.compute_dense_reward(None, None, info)
        assert torch.isfinite(reward).all(), reward
        # 6 + (openness + static + robot static) / 3 with all three terms in [0, 1]
        assert ((reward >= 6.0) & (reward <= 7.0)).all(), reward
        info["is_obj_grasped"][:] = False  # released: upstream's ungrasp bonus of 16
        released = u.compute_dense_reward(None, None, info)
        assert (released > reward).all() and (released <= 6 + 18 / 3).all(), released


def test_place_sphere_reward_matches_upstream_on_panda():
    from mani_skill.envs.tasks.tabletop.place_sphere import PlaceSphereEnv

    with reset_env("panda", "PlaceSphere", 1) as u:
        info = u.evaluate()
        for on_bin, grasped in ((False, False), (True, False), (True, True)):
            info["is_obj_on_bin"][:] = on_bin
            info["is_obj_grasped"][:] = grasped
            info["success"][:] = False
            torch.testing.assert_close(
                u.compute_dense_reward(None, None, info),
                PlaceSphereEnv.compute_dense_reward(u, None, None, info),
            )
