"""LiftPegUpright expert (after ManiSkill's Panda solution, in world-frame terms).

Grasp the lying peg near one end with a loose grip, lift it high, tilt the wrist so the
peg swings down and hangs vertically in the fingers, lower it onto the table, let go.
"""

from __future__ import annotations

import numpy as np
import sapien

from motif_rl.experts.grasping import DOWN, above, top_down_grasp
from motif_rl.experts.planner import EmbodimentPlanner, rotate_about

GRASP_OFFSET = 0.10  # from the peg centre towards one end (m)
LOOSE_GRIP = 0.3  # gripper command, fraction of the way from closed to open: the peg can pivot
LIFT = 0.30  # lift height of the TCP (m)
TILT = np.pi / 5  # wrist tilt that lets the peg swing down (rad)
LOWER = 0.13  # how far the hanging peg is lowered before release (m): its foot presses on the table


def solve(planner: EmbodimentPlanner) -> None:
    env = planner.base_env
    spec = planner.embodiment
    grasp = top_down_grasp(planner, env.peg)
    closing = grasp.to_transformation_matrix()[:3, planner.closing_index]
    along = np.cross(closing, DOWN)  # horizontal, along the peg
    # Hold the end nearer the robot: the short arms reach it straight down.
    if np.linalg.norm((grasp.p + along * GRASP_OFFSET - planner.base_pose.p)[:2]) > np.linalg.norm(
        (grasp.p - along * GRASP_OFFSET - planner.base_pose.p)[:2]
    ):
        along = -along
    grasp = sapien.Pose(grasp.p + along * GRASP_OFFSET, grasp.q)
    planner.move_to(above(grasp, 0.05), what="pre-grasp")
    planner.move_to(grasp, method="screw", what="grasp", refine_steps=8)
    planner.close_gripper(t=10, gripper_state=spec.gripper_closed + LOOSE_GRIP * (spec.gripper_open - spec.gripper_closed))
    lifted = planner.move_to(above(grasp, LIFT), what="lift", tilt=True)
    # Tilt the wrist so the long end (at -along) drops first; the other way if unreachable.
    signs = sorted((1.0, -1.0), key=lambda s: (rotate_about(closing, s * TILT, sapien.Pose()).to_transformation_matrix()[:3, :3] @ -along)[2])
    for sign in signs:
        tilted = rotate_about(closing, sign * TILT, lifted)
        lowered = sapien.Pose(tilted.p - np.array([0, 0, LOWER]), tilted.q)
        if planner.reachable(tilted, "screw") and planner.reachable(lowered, "ik"):
            break
    else:
        tilted = lowered = None
    if tilted is not None:
        planner.move_to(tilted, method="screw", what="tilt")
        planner.move_to(lowered, method="screw", what="lower")
    else:  # the peg swings down anyway in the loose grip: just lower it
        planner.move_to(sapien.Pose(lifted.p - np.array([0, 0, LOWER]), lifted.q), what="lower", tilt=True)
    planner.open_gripper()
    planner.hold(20)
