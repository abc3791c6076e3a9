"""PullCube expert: close the gripper, lower it on the far side of the cube, pull it back."""

from __future__ import annotations

from motif_rl.experts.planner import EmbodimentPlanner
from motif_rl.experts.pushing import push_to


def solve(planner: EmbodimentPlanner) -> None:
    # The goal lies behind the cube (towards the robot): pushing towards it from the far side is a
    # pull.
    env = planner.base_env
    push_to(planner, env.obj, env.goal_region, half_size=float(env.cube_half_size))
