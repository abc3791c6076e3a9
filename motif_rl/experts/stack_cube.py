"""StackCube expert: pick cube A, put it on cube B, let go."""

from __future__ import annotations

import numpy as np

from motif_rl.experts.grasping import actor_position, pick, place_and_release, top_down_grasp
from motif_rl.experts.planner import EmbodimentPlanner


def solve(planner: EmbodimentPlanner) -> None:
    env = planner.base_env
    grasp = top_down_grasp(planner, env.cubeA)
    pick(planner, grasp, lift=0.1)
    size = 2 * float(env.cube_half_size[2])
    target = actor_position(env.cubeB) + np.array([0.0, 0.0, size + 0.005])
    place_and_release(planner, env.cubeA, target)
