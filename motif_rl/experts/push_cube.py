"""PushCube expert: close the gripper, lower it behind the cube, push it into the goal."""

from __future__ import annotations

from motif_rl.experts.planner import EmbodimentPlanner
from motif_rl.experts.pushing import push_to


def solve(planner: EmbodimentPlanner) -> None:
    env = planner.base_env
    push_to(planner, env.obj, env.goal_region, half_size=float(env.cube_half_size))
