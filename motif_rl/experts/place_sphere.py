"""PlaceSphere expert: pick the sphere, lower it into the bin, let go.

The fingers close along the bin's diagonal (yaw 45°), where its walls are farthest apart.
"""

from __future__ import annotations

import numpy as np

from motif_rl.experts.grasping import actor_position, pick, place_and_release, top_down_grasp
from motif_rl.experts.planner import EmbodimentPlanner

GRASP_DEPTH = 0.01  # TCP this far below the sphere's centre (m)


def solve(planner: EmbodimentPlanner) -> None:
    env = planner.base_env
    # Grasp below the centre: fingertips above the equator would squeeze the sphere out.
    center = actor_position(env.obj) - np.array([0.0, 0.0, GRASP_DEPTH])
    grasp = top_down_grasp(planner, env.obj, center=center, yaw_offset=np.pi / 4)
    pick(planner, grasp, lift=0.1)
    floor = float(env.block_half_size[0])  # half thickness of the bin's base plate
    target = actor_position(env.bin) + np.array([0.0, 0.0, env.radius + floor + 0.012])
    place_and_release(planner, env.obj, target)
