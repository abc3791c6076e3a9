"""Env factories for the evaluation runner's robustness tests (imported by worker processes)."""

import os

from motif_rl.envs import make_env


def raising_on_pick_cube(robot, task, **kwargs):
    """A simulator error in PickCube; every other pair is the real env."""
    if task == "PickCube":
        raise RuntimeError("simulated simulator error")
    return make_env(robot, task, **kwargs)


def dying_on_pick_cube(robot, task, **kwargs):
    """The worker process dies outright (as on a segfault) in PickCube."""
    if task == "PickCube":
        os._exit(3)
    return make_env(robot, task, **kwargs)
