"""Motion-planning experts: one per task, written once for every two-finger robot.

``run_expert(env, seed)`` resets a motif-rl ManiSkill env (``make_maniskill_env``) to
``seed`` and drives it with the task's expert through :class:`EmbodimentPlanner`.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable
from dataclasses import dataclass

from motif_rl.experts import (
    lift_peg_upright,
    pick_cube,
    place_sphere,
    pull_cube,
    push_cube,
    stack_cube,
)
from motif_rl.experts.collision_meshes import ensure_convex_collision_meshes
from motif_rl.experts.planner import EmbodimentPlanner, EpisodeSucceeded, ExpertFailure

EXPERTS: dict[str, Callable[[EmbodimentPlanner], None]] = {
    "PushCube": push_cube.solve,
    "PlaceSphere": place_sphere.solve,
    "PullCube": pull_cube.solve,
    "LiftPegUpright": lift_peg_upright.solve,
    "PickCube": pick_cube.solve,
    "StackCube": stack_cube.solve,
}


@dataclass
class ExpertResult:
    """Outcome of one expert episode."""

    # Whether the episode reached the task's success.
    success: bool
    # Env steps taken.
    steps: int
    # Why it failed ("" on success).
    reason: str = ""


def get_expert(task: str) -> Callable[[EmbodimentPlanner], None]:
    if task not in EXPERTS:
        raise KeyError(f"no expert for task {task!r}; experts exist for: {', '.join(EXPERTS)}")
    return EXPERTS[task]


def run_expert(env, seed: int, task: str | None = None) -> ExpertResult:
    """Reset ``env`` with ``seed`` and run its task's expert until success or failure."""
    base = env.unwrapped
    task = task or base.pair_spec.task
    expert = get_expert(task)
    env.reset(seed=seed)
    planner = EmbodimentPlanner(env)
    try:
        # mplib/toppra print on some failures; keep progress bars readable.
        with contextlib.redirect_stdout(io.StringIO()):
            expert(planner)
    except EpisodeSucceeded:
        return ExpertResult(True, planner.elapsed_steps)
    except ExpertFailure as err:
        return ExpertResult(False, planner.elapsed_steps, str(err))
    success = bool(planner.last_info.get("success", False))
    return ExpertResult(
        success,
        planner.elapsed_steps,
        "" if success else "task not solved at the end of the expert",
    )


__all__ = [
    "EXPERTS",
    "EmbodimentPlanner",
    "ExpertFailure",
    "ExpertResult",
    "ensure_convex_collision_meshes",
    "get_expert",
    "run_expert",
]
