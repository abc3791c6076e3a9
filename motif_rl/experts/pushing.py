"""Non-prehensile pushing along the line from an object to its goal (PushCube, PullCube)."""

from __future__ import annotations

import numpy as np
import sapien

from motif_rl.experts.grasping import DOWN, above, actor_position
from motif_rl.experts.planner import TILTS, EmbodimentPlanner, ExpertFailure


def push_to(
    planner: EmbodimentPlanner, obj, goal, half_size: float, gap: float = 0.03, short: float = 0.03
) -> None:
    """Push ``obj`` (a box of ``half_size``) in the plane until its centre reaches ``goal``.

    The closed gripper, pointing down, is lowered ``gap`` behind the object's face (on the
    side away from the goal), then moved straight along the object→goal line until the
    object's centre is ``short`` before the goal's centre (well inside the goal region; at most
    30 % of the env's ``goal_radius``, so small goals are reached too).
    """
    # Stop ``short`` of the goal centre, but well inside a small goal (success is
    # distance < goal_radius): at most 30 % of the task's goal radius.
    radius = getattr(planner.base_env, "goal_radius", None)
    if radius is not None:
        short = min(short, 0.3 * float(radius))
    obj_p, goal_p = actor_position(obj), actor_position(goal)
    direction = goal_p - obj_p
    direction[2] = 0.0
    direction /= np.linalg.norm(direction)
    # Fingers close across the push line: their flat sides face the object.
    closing = np.cross(DOWN, direction)
    if closing @ planner.closing_direction < 0:
        closing = -closing
    height = half_size  # push at the object's mid-height
    start = obj_p - direction * (half_size + gap)
    end = goal_p - direction * (half_size + gap + short)
    start[2] = end[2] = height
    straight = planner.grasp_pose(DOWN, closing, start)
    # Straight down if the arm can, else tilted away from the base (same tilt for the whole push).
    for tilt in TILTS:
        q = planner.tilted(straight, tilt).q
        first, last = sapien.Pose(start, q), sapien.Pose(end, q)
        if (
            planner.reachable(first, "ik")
            and planner.reachable(last, "ik")
            and planner.reachable(above(first, 0.08), "auto")
        ):
            break
    else:
        raise ExpertFailure(
            f"no reachable push from {np.round(start, 3).tolist()} to {np.round(end, 3).tolist()}"
        )
    planner.close_gripper()
    planner.move_to(above(first, 0.08), what="pre-push")
    planner.move_to(first, method="screw", what="push start")
    planner.move_to(last, method="screw", what="push end")
    planner.hold(10)
