"""The pushing experts' geometry: push height from the fingers, push end from the goal radius."""

from types import SimpleNamespace

import numpy as np
import pytest

from motif_rl.experts.pushing import (
    CLEARANCE,
    GOAL_FRACTION,
    derived_push_height,
    push_height,
    push_line,
)

HALF = 0.02  # PushCube / PullCube cube half size
# (tip, back) of the built-in robots' fingers along the approach axis (m, TCP frame), as
# finger_span measures them (test_builtin_robots_push_at_mid_height checks the live values).
BUILTIN_SPANS = {"panda": (0.010, -0.045), "xarm6": (-0.001, -0.038), "widowxai": (0.0, -0.070)}


@pytest.mark.parametrize("robot", sorted(BUILTIN_SPANS))
def test_builtin_finger_geometry_keeps_the_mid_height_push(robot):
    assert derived_push_height(HALF, *BUILTIN_SPANS[robot]) == HALF


def test_short_fingers_push_higher_so_the_hand_clears_the_cube():
    tip, back = 0.0, -0.015  # 1.5 cm fingers ending at the TCP
    h = derived_push_height(HALF, tip, back)
    assert h > HALF
    assert h - back >= 2 * HALF + CLEARANCE - 1e-12  # the hand above the fingers clears the top
    assert h - tip < 2 * HALF  # the tips still touch the cube


def test_fingertips_far_beyond_the_tcp_stay_off_the_table():
    h = derived_push_height(HALF, 0.03, -0.05)
    assert h - 0.03 == pytest.approx(CLEARANCE)


def test_tiny_fingers_still_touch_the_cube():
    h = derived_push_height(HALF, 0.0, -0.002)
    assert h - 0.0 < 2 * HALF  # capped: the tips reach below the cube's top


def _planner(expert: dict):
    return SimpleNamespace(base_env=SimpleNamespace(pair_spec=SimpleNamespace(expert=expert)))


def test_env_spec_push_height_wins_over_the_fingers():
    assert push_height(_planner({"push_height": 0.031}), HALF) == 0.031


def _legacy_line(obj, goal, half, gap=0.03, short=0.03):
    """HEAD's pushing.py before the fix (0.1 m goals: short = min(0.03, 0.3 r) = 0.03)."""
    d = goal - obj
    d[2] = 0.0
    d /= np.linalg.norm(d)
    start, end = obj - d * (half + gap), goal - d * (half + gap + short)
    start[2] = end[2] = half
    return start, end


def test_upstream_goal_radius_keeps_the_push_bit_for_bit():
    obj, goal = np.array([0.03, -0.02, HALF]), np.array([0.23, 0.01, 0.0])
    start, end, _ = push_line(obj.copy(), goal.copy(), HALF, HALF, goal_radius=0.1)
    old_start, old_end = _legacy_line(obj.copy(), goal.copy(), HALF)
    assert np.array_equal(start, old_start) and np.array_equal(end, old_end)


@pytest.mark.parametrize("radius", [0.1, 0.05, 0.04, 0.025, 0.015])
def test_the_cube_ends_well_inside_the_goal(radius):
    obj, goal = np.array([0.0, 0.0, HALF]), np.array([0.1 + radius, 0.0, 0.0])
    _, end, direction = push_line(obj, goal, HALF, HALF, goal_radius=radius)
    # Fingers of no thickness touch the cube's face at the TCP: its centre ends half_size ahead
    # (thicker fingers push it further, by their half thickness).
    cube_end = end + direction * HALF
    remaining = float((goal - cube_end) @ direction)
    assert 0 < remaining <= GOAL_FRACTION * radius + 1e-12
    assert remaining < radius


@pytest.mark.sim
@pytest.mark.parametrize("robot", sorted(BUILTIN_SPANS))
def test_builtin_robots_push_at_mid_height(robot):
    """The three built-in robots push exactly as before the push height was derived."""
    from motif_rl.envs import make_maniskill_env
    from motif_rl.experts.planner import EmbodimentPlanner
    from motif_rl.experts.pushing import finger_span

    env = make_maniskill_env(robot, "PushCube")
    try:
        env.reset(seed=0)
        planner = EmbodimentPlanner(env)
        tip, back = finger_span(planner)
        assert (tip, back) == pytest.approx(BUILTIN_SPANS[robot], abs=0.002)
        half = float(env.unwrapped.cube_half_size)
        assert push_height(planner, half) == half == HALF
    finally:
        env.close()
