"""LiftPegUpright expert (after ManiSkill's Panda solution, in world-frame terms).

Grasp the lying peg near one end with a loose grip, lift it high so it swings down in the
fingers (tilting the wrist when it still hangs far from vertical), lower it onto the table,
push the grasp point over the peg's foot until the peg stands straight, let go, back off.
"""

from __future__ import annotations

import numpy as np
import sapien

from motif_rl.experts.grasping import DOWN, above, backed_off, top_down_grasp
from motif_rl.experts.planner import EmbodimentPlanner, rotate_about

GRASP_OFFSET = 0.10  # from the peg centre towards one end (m)
LOOSE_GRIP = 0.3  # gripper command, fraction of the way from closed to open: the peg can pivot
LIFT = 0.30  # lift height of the TCP (m)
TILT = np.pi / 5  # wrist tilt that lets the peg swing down (rad)
# Tilt the wrist only if the lifted peg hangs further than this from vertical (rad). Measured
# after the lift: Panda 25-28° (needs the tilt), WidowX AI 7-18° (tilting anyway dropped the
# peg on 1 of 60 seeds).
TILT_IF_LEANING = np.radians(15.0)
LOWER = 0.13  # how far the hanging peg is lowered before release (m): its foot presses on the table
STRAIGHTEN_TRIES = 3  # closed-loop corrections of the standing peg's lean before release
STRAIGHTEN_FRACTIONS = (
    1.0,
    0.75,
    0.5,
)  # parts of a correction tried when the whole has no screw path
STRAIGHTEN_TOL = 0.003  # TCP corrections shorter than this (m) are skipped: the peg is upright
RETREAT = 0.05  # back-off along the approach axis after release (m)


def peg_axis(peg) -> np.ndarray:
    """World direction (3,) of the peg's long axis (its x axis), pointing up."""
    axis = peg.pose.sp.to_transformation_matrix()[:3, 0]
    return axis if axis[2] >= 0 else -axis


def upright_shift(grip: np.ndarray, foot: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Horizontal move (3,) of the point ``grip`` that stands a peg up about its ``foot``.

    A point at distance ``s = (grip - foot) . axis`` up a peg leaning along the unit ``axis``
    sits ``s * axis_xy`` off the vertical through the foot; ``-s * axis_xy`` brings it over.
    """
    return -((grip - foot) @ axis) * np.array([axis[0], axis[1], 0.0])


def straighten(planner: EmbodimentPlanner, peg, half_length: float) -> None:
    """Move the TCP horizontally (:func:`upright_shift`, measured again after each move) until
    the peg standing on the table is upright, before the gripper lets go."""
    for _ in range(STRAIGHTEN_TRIES):
        axis = peg_axis(peg)
        tcp = planner.base_env.agent.tcp.pose.sp
        shift = upright_shift(tcp.p, peg.pose.sp.p - half_length * axis, axis)
        if np.linalg.norm(shift) < STRAIGHTEN_TOL:
            return
        # The whole correction may have no screw path while most of it does: the next try
        # measures the lean again and does the rest.
        for fraction in STRAIGHTEN_FRACTIONS:
            target = sapien.Pose(tcp.p + fraction * shift, tcp.q)
            if planner.reachable(target, "screw"):
                planner.move_to(target, method="screw", what="straighten")
                break
        else:
            return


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
    planner.close_gripper(
        t=10,
        gripper_state=spec.gripper_closed + LOOSE_GRIP * (spec.gripper_open - spec.gripper_closed),
    )
    lifted = planner.move_to(above(grasp, LIFT), what="lift", tilt=True)
    tilted = lowered = None
    if np.arccos(min(1.0, peg_axis(env.peg)[2])) > TILT_IF_LEANING:
        # Tilt the wrist so the long end (at -along) drops first; the other way if unreachable.
        signs = sorted(
            (1.0, -1.0),
            key=lambda s: (
                rotate_about(closing, s * TILT, sapien.Pose()).to_transformation_matrix()[:3, :3]
                @ -along
            )[2],
        )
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
    else:  # the peg hangs (nearly) vertically in the loose grip already: just lower it
        planner.move_to(
            sapien.Pose(lifted.p - np.array([0, 0, LOWER]), lifted.q), what="lower", tilt=True
        )
    straighten(planner, env.peg, env.peg_half_length)
    planner.open_gripper()
    planner.hold(4)
    # Back off along the approach axis: moving straight up could drag the standing peg.
    retreat = backed_off(planner, planner.base_env.agent.tcp.pose.sp, RETREAT)
    if planner.reachable(retreat, "screw"):
        planner.move_to(retreat, method="screw", what="retreat")
    planner.hold(20)
