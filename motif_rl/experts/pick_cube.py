"""PickCube expert: top-down grasp, then carry the cube to the goal point and hold still."""

from __future__ import annotations

import sapien

from motif_rl.experts.grasping import actor_position, pick, tcp_pose, top_down_grasp
from motif_rl.experts.planner import EmbodimentPlanner


def solve(planner: EmbodimentPlanner) -> None:
    env = planner.base_env
    grasp = top_down_grasp(planner, env.cube)
    pick(planner, grasp, lift=0.05)
    tcp = tcp_pose(planner)
    # Move the TCP by the cube→goal offset (the cube may sit slightly off the TCP in the grasp).
    goal = sapien.Pose(tcp.p + actor_position(env.goal_site) - actor_position(env.cube), tcp.q)
    planner.move_to(goal, what="goal", tilt=True)
    planner.hold(25)  # success needs the robot to be still
