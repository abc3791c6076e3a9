"""LiftPegUpright expert: the lean correction before release (without it the WidowX AI leaves the
peg leaning)."""

import numpy as np
import pytest

from motif_rl.experts.lift_peg_upright import upright_shift


def test_upright_shift_brings_the_held_point_over_the_foot():
    lean = np.radians(12.0)
    axis = np.array([-np.sin(lean), 0.0, np.cos(lean)])  # leaning towards -x
    foot = np.array([0.05, -0.02, 0.0])
    side = np.array([0.0, 0.015, 0.0])  # the fingers hold the peg 1.5 cm off its axis
    grip = foot + 0.2 * axis + side
    shift = upright_shift(grip, foot, axis)
    assert shift[2] == 0.0 and shift[0] > 0  # horizontal, against the lean
    assert np.allclose((grip + shift)[:2], (foot + side)[:2])  # right above the foot
    assert np.allclose(
        upright_shift(grip, foot, np.array([0.0, 0.0, 1.0])), 0.0
    )  # upright: no move


@pytest.mark.sim
def test_widowxai_stands_the_peg_up_on_seeds_it_used_to_leave_leaning():
    from motif_rl.envs import make_maniskill_env
    from motif_rl.experts import run_expert

    env = make_maniskill_env("widowxai", "LiftPegUpright", obs="state")
    try:
        results = [
            run_expert(env, seed) for seed in (0, 24)
        ]  # both failed before the straightening step
    finally:
        env.close()
    assert all(r.success for r in results), [r.reason for r in results]
