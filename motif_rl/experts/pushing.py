"""Non-prehensile pushing along the line from an object to its goal (PushCube, PullCube).

Two things depend on the robot and the task, not on a hand-tuned constant:

- **where the push ends**: the object's centre must end well inside the goal region (success
  is a distance below the task's ``goal_radius``), whatever the radius (:func:`push_line`);
- **how high the TCP pushes**: at the object's mid-height when the fingers allow it, higher
  when they are short (the hand above them would land on the object) or reach far beyond the
  TCP (their tips would scrape the table) (:func:`push_height`). A robot's env spec may set it
  (``expert: {push_height: ...}``, docs/embodiments.md).
"""

from __future__ import annotations

import numpy as np
import sapien

from motif_rl.experts.grasping import DOWN, above, actor_position
from motif_rl.experts.planner import TILTS, EmbodimentPlanner, ExpertFailure

# Margin (m) kept between the fingertips and the table, and between the hand above the
# fingers and the top of the pushed object.
CLEARANCE = 0.005
# The fingertips reach at least this far (m) below the top of the object: some contact.
MIN_CONTACT = 0.005
# The pushed object's centre ends at most this fraction of the goal radius before the goal's
# centre (upstream's 0.1 m goals: 0.06 m, i.e. the ``gap + short`` the experts always used).
GOAL_FRACTION = 0.7


def finger_span(planner: EmbodimentPlanner) -> tuple[float, float]:
    """(tip, back) of the two finger links along the TCP's approach axis (m, TCP frame).

    ``tip``: how far the fingertips reach beyond the TCP (> 0: past it, towards the object);
    ``back``: where the fingers end towards the wrist (< tip). Measured on the fingers'
    collision geometry (``agent.finger1_link`` / ``finger2_link``) in the current pose.
    """
    from mani_skill.utils.geometry.trimesh_utils import get_component_mesh

    agent = planner.base_env.agent
    tcp = agent.tcp.pose.sp.to_transformation_matrix()
    along = []
    for link in (agent.finger1_link, agent.finger2_link):
        mesh = get_component_mesh(link._objs[0], to_world_frame=True)
        if mesh is None:
            raise ExpertFailure(f"finger link {link.name} has no collision geometry to push with")
        local = (np.asarray(mesh.vertices, dtype=np.float64) - tcp[:3, 3]) @ tcp[:3, :3]
        along.append(local[:, planner.approach_index])
    values = np.concatenate(along)
    return float(values.max()), float(values.min())


def derived_push_height(half_size: float, tip: float, back: float) -> float:
    """TCP height (m above the table) for pushing a box of ``half_size`` with fingers spanning
    ``[back, tip]`` along the approach axis (:func:`finger_span`), pointing down.

    The object's mid-height (``half_size``) unless the fingertips would come closer than
    :data:`CLEARANCE` to the table, or the hand above the fingers would come closer than that
    to the object's top (short fingers): then as high as needed, but never so high that the
    tips miss the object (at least :data:`MIN_CONTACT` below its top).
    """
    top = 2.0 * half_size
    height = max(half_size, tip + CLEARANCE, top + CLEARANCE + back)
    return min(height, top - MIN_CONTACT + tip)


def push_height(planner: EmbodimentPlanner, half_size: float) -> float:
    """The pair's ``expert.push_height`` when its env spec sets one, else
    :func:`derived_push_height` from the robot's fingers."""
    pair = getattr(planner.base_env, "pair_spec", None)
    fixed = getattr(pair, "expert", {}).get("push_height") if pair is not None else None
    if fixed is not None:
        return float(fixed)
    return derived_push_height(half_size, *finger_span(planner))


def push_line(
    obj_p: np.ndarray,
    goal_p: np.ndarray,
    half_size: float,
    height: float,
    goal_radius: float | None = None,
    gap: float = 0.03,
    short: float = 0.03,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start, end, direction) of a push: TCP positions (3,) and the unit push direction (3,).

    The TCP starts ``half_size + gap`` behind the object's centre (on the side away from the
    goal) and moves along the object→goal line to ``half_size + gap + short`` before the goal's
    centre. The fingers touch the object only after ``gap``, so its centre ends ``gap + short``
    before the goal's centre (less the fingers' half thickness along the push): for a goal of
    ``goal_radius`` that is capped at :data:`GOAL_FRACTION` of the radius (upstream's 0.1 m
    goals: 0.06 m, unchanged), so a small goal is entered too (``short`` may turn negative).
    """
    direction = np.asarray(goal_p, dtype=np.float64) - np.asarray(obj_p, dtype=np.float64)
    direction[2] = 0.0
    direction /= np.linalg.norm(direction)
    if goal_radius is not None:
        short = min(short, GOAL_FRACTION * float(goal_radius) - gap)
    start = obj_p - direction * (half_size + gap)
    end = goal_p - direction * (half_size + gap + short)
    start[2] = end[2] = height
    return start, end, direction


def push_to(
    planner: EmbodimentPlanner, obj, goal, half_size: float, gap: float = 0.03, short: float = 0.03
) -> None:
    """Push ``obj`` (a box of ``half_size``) in the plane until its centre is in ``goal``.

    The closed gripper, pointing down at :func:`push_height`, is lowered ``gap`` behind the
    object's face, then moved straight along the object→goal line (:func:`push_line`).
    """
    radius = getattr(planner.base_env, "goal_radius", None)
    start, end, direction = push_line(
        actor_position(obj),
        actor_position(goal),
        half_size,
        push_height(planner, half_size),
        radius,
        gap,
        short,
    )
    # Fingers close across the push line: their flat sides face the object.
    closing = np.cross(DOWN, direction)
    if closing @ planner.closing_direction < 0:
        closing = -closing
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
