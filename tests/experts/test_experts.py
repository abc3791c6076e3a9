"""Every (robot, task) expert solves its task (two fixed seeds per pair: CI-sized)."""

import numpy as np
import pytest

from motif_rl.envs import all_pairs, make_maniskill_env
from motif_rl.experts import EXPERTS, get_expert, run_expert
from motif_rl.experts.planner import EmbodimentPlanner

pytestmark = pytest.mark.sim


@pytest.mark.parametrize("robot,task", all_pairs())
def test_expert_solves_pair(robot, task):
    env = make_maniskill_env(robot, task, obs="state")
    try:
        results = [run_expert(env, seed) for seed in (1, 2)]
    finally:
        env.close()
    assert sum(r.success for r in results) >= 1, [r.reason for r in results]
    for r in results:
        if r.success:
            assert 0 < r.steps <= env.unwrapped.pair_spec.max_episode_steps


@pytest.mark.parametrize("robot", ["panda", "widowxai"])
def test_grasp_pose_puts_the_robots_own_axes_where_asked(robot):
    env = make_maniskill_env(robot, "PickCube")
    try:
        env.reset(seed=0)
        planner = EmbodimentPlanner(env)
        pose = planner.grasp_pose([0, 0, -1], [0, 1, 0], [0.1, 0.2, 0.3])
        R = pose.to_transformation_matrix()[:3, :3]
        assert np.allclose(
            R[:, "xyz".index(planner.embodiment.approach_axis)], [0, 0, -1], atol=1e-6
        )
        assert np.allclose(R[:, planner.closing_index], [0, 1, 0], atol=1e-6)
        assert np.isclose(np.linalg.det(R), 1.0)
        # The fingers really close along the axis the planner found.
        agent = env.unwrapped.agent
        between = agent.finger1_link.pose.sp.p - agent.finger2_link.pose.sp.p
        tcp_R = agent.tcp.pose.sp.to_transformation_matrix()[:3, :3]
        assert abs((tcp_R.T @ between)[planner.closing_index]) > 0.9 * np.linalg.norm(between)
    finally:
        env.close()


def test_expert_registry_covers_every_task_and_rejects_unknown():
    from motif_rl.envs import list_tasks

    assert set(EXPERTS) == set(list_tasks())
    with pytest.raises(KeyError, match="no expert for task 'Nope'"):
        get_expert("Nope")


def test_control_mode_mismatch_is_rejected():
    import gymnasium as gym

    from motif_rl.envs.variants import variant_class

    variant_class("panda", "PushCube")
    env = gym.make(
        "Motif-PushCube-panda-v1", obs_mode="state_dict", control_mode="pd_ee_delta_pose"
    )
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match="needs control_mode='pd_joint_pos'"):
            EmbodimentPlanner(env)
    finally:
        env.close()
