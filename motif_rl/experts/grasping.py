"""Grasp poses from the task state: top-down grasps of boxes and spheres, for any robot."""

from __future__ import annotations

import numpy as np
import sapien
from mani_skill.examples.motionplanning.base_motionplanner.utils import (
    compute_grasp_info_by_obb,
    get_actor_obb,
)

from motif_rl.experts.planner import DOWN, TILTS, EmbodimentPlanner, ExpertFailure, rotate_about

UP = -DOWN
SETTLE_STEPS = 8  # extra steps at the grasp pose so the arm's PD loop converges before closing
GRIP_STEPS = 10  # steps spent closing the gripper


def actor_position(actor) -> np.ndarray:
    """World position (3,) of a ManiSkill actor of a single env."""
    return actor.pose.sp.p.astype(np.float64)


def top_down_grasp(
    planner: EmbodimentPlanner,
    actor,
    center: np.ndarray | None = None,
    yaws: tuple[float, ...] = (0.0, np.pi / 2, -np.pi / 2, np.pi),
    yaw_offset: float = 0.0,
    pre_distance: float = 0.05,
) -> sapien.Pose:
    """A reachable grasp of ``actor`` from above, closing across its shortest horizontal side.

    The closing axis starts from the OBB side closest to the TCP's current closing
    direction (least wrist rotation); ``yaws`` (about world z) are tried in order, first
    straight down, then tilted away from the base (:data:`~motif_rl.experts.planner.TILTS`,
    only with the fingers closing within 45° of the tilt axis, so their pads stay on the
    sides). Reachable means the pre-grasp pose has a plan and the grasp has an IK solution.
    """
    obb = get_actor_obb(actor)
    info = compute_grasp_info_by_obb(
        obb, approaching=DOWN, target_closing=planner.closing_direction, depth=0.0
    )
    center = actor_position(actor) if center is None else center
    base = planner.grasp_pose(DOWN, info["closing"], center)
    radial = center - planner.base_pose.p
    tilt_axis = np.cross(DOWN, radial / np.linalg.norm(radial))
    for tilt in TILTS:
        for yaw in yaws:
            pose = rotate_about(UP, yaw + yaw_offset, base)
            if tilt > 0 and abs(axis_of(pose, planner.closing_index) @ tilt_axis) < 0.7:
                continue
            pose = planner.tilted(pose, tilt)
            if planner.reachable(
                backed_off(planner, pose, pre_distance), method="auto"
            ) and planner.reachable(pose, method="ik"):
                return pose
    raise ExpertFailure(f"no reachable grasp of {actor.name}")


def axis_of(pose: sapien.Pose, index: int) -> np.ndarray:
    """World direction of axis ``index`` of a TCP ``pose``."""
    return pose.to_transformation_matrix()[:3, index]


def backed_off(planner: EmbodimentPlanner, pose: sapien.Pose, distance: float) -> sapien.Pose:
    """``pose`` moved ``distance`` back along its own approach axis (the pre-grasp pose)."""
    return sapien.Pose(pose.p - axis_of(pose, planner.approach_index) * distance, pose.q)


def above(pose: sapien.Pose, height: float) -> sapien.Pose:
    """The same orientation, ``height`` metres higher (world z)."""
    return sapien.Pose(pose.p + UP * height, pose.q)


def pick(
    planner: EmbodimentPlanner, grasp: sapien.Pose, pre_distance: float = 0.05, lift: float = 0.1
) -> sapien.Pose:
    """Reach the pre-grasp pose, move in, close the gripper, lift; returns the lift pose."""
    planner.move_to(backed_off(planner, grasp, pre_distance), what="pre-grasp")
    planner.move_to(grasp, method="screw", what="grasp", refine_steps=SETTLE_STEPS)
    planner.close_gripper(t=GRIP_STEPS)
    return planner.move_to(above(grasp, lift), what="lift", tilt=True)


def tcp_pose(planner: EmbodimentPlanner) -> sapien.Pose:
    return planner.base_env.agent.tcp.pose.sp


def place_and_release(
    planner: EmbodimentPlanner,
    held,
    target: np.ndarray,
    pre_height: float = 0.05,
    retreat: float = 0.05,
) -> None:
    """Carry the grasped actor ``held`` until its centre is at ``target`` (from above), open,
    retreat."""
    tcp = tcp_pose(planner)
    place = sapien.Pose(tcp.p + (target - actor_position(held)), tcp.q)
    planner.move_to(above(place, pre_height), what="pre-place", tilt=True)
    tcp = tcp_pose(planner)  # the hand may have tilted: aim the held object again
    place = sapien.Pose(tcp.p + (target - actor_position(held)), tcp.q)
    planner.move_to(place, method="screw", what="place")
    planner.open_gripper()
    planner.hold(4)
    planner.move_to(above(tcp_pose(planner), retreat), method="screw", what="retreat", tilt=True)
    planner.hold(20)
