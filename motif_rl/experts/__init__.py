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

# ExpertResult.reason of an episode whose success did not survive its hold steps.
LOST_WHILE_HOLDING = "success lost while holding"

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
    # Of ``steps``, those recorded after the first success holding its targets (hold_steps).
    held: int = 0


def get_expert(task: str) -> Callable[[EmbodimentPlanner], None]:
    if task not in EXPERTS:
        raise KeyError(f"no expert for task {task!r}; experts exist for: {', '.join(EXPERTS)}")
    return EXPERTS[task]


def run_expert(env, seed: int, task: str | None = None, hold_steps: int = 0) -> ExpertResult:
    """Reset ``env`` with ``seed`` and run its task's expert until success or failure.

    ``hold_steps`` > 0: after the first success, step that many more times with the last
    commanded targets (arm joints and gripper unchanged; fewer if the episode truncates), so
    the episode shows the solved state held. It then succeeds only if its last step is a
    success ("success lost while holding" otherwise). ``steps`` counts every step taken.
    """
    if hold_steps < 0:
        raise ValueError(f"hold_steps must be >= 0, got {hold_steps}")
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
        held = planner.hold_after_success(hold_steps)
        if held and not bool(planner.last_info["success"]):
            return ExpertResult(
                False,
                planner.elapsed_steps,
                f"{LOST_WHILE_HOLDING} [after {held} of {hold_steps} hold steps: "
                f"{end_state_reason(base, planner.last_info)}]",
                held,
            )
        return ExpertResult(True, planner.elapsed_steps, held=held)
    except ExpertFailure as err:
        return ExpertResult(False, planner.elapsed_steps, str(err))
    success = bool(planner.last_info.get("success", False))
    return ExpertResult(
        success, planner.elapsed_steps, "" if success else end_state_reason(base, planner.last_info)
    )


def end_state_reason(base_env, info: dict) -> str:
    """Why an expert that ran to its end did not solve the task, measured on the final state:
    ``"<cause> [<numbers>]"`` (failure tables group by the text before `` [``).

    Causes: "grasp slipped" (a ``*grasp*`` flag of the task is false), "object off-goal at the
    end" (the first task entity is away from the second), else "task not solved at the end".
    """
    import numpy as np

    flags = {
        k: bool(v.reshape(-1)[0]) if hasattr(v, "reshape") else bool(v)
        for k, v in info.items()
        if k.startswith("is_") and getattr(v, "numel", lambda: 1)() == 1
    }
    false = [k for k, v in flags.items() if not v]
    names = list(getattr(base_env.pair_spec, "entities", ()))
    pos = {}
    for n in names:
        try:
            pos[n] = np.asarray(getattr(base_env, n).pose.sp.p, dtype=np.float64)
        except AttributeError:
            continue
    facts = [f"{k}=False" for k in false]
    try:
        tcp = np.asarray(base_env.agent.tcp.pose.sp.p, dtype=np.float64)
    except AttributeError:
        tcp = None
    if names and names[0] in pos and tcp is not None:
        facts.append(f"TCP {np.linalg.norm(tcp - pos[names[0]]):.3f} m from {names[0]}")
    if len(names) >= 2 and names[0] in pos and names[1] in pos:
        d = pos[names[0]] - pos[names[1]]
        facts.append(
            f"{names[0]} {np.linalg.norm(d[:2]):.3f} m (xy) / {abs(d[2]):.3f} m (z) from {names[1]}"
        )
        if hasattr(base_env, "goal_radius"):
            facts.append(f"goal_radius {float(base_env.goal_radius):.3f} m")
    if any("grasp" in k for k in false):
        cause = "grasp slipped"
    elif len(names) >= 2 and names[0] in pos and names[1] in pos:
        cause = "object off-goal at the end"
    else:
        cause = "task not solved at the end"
    return f"{cause} [{'; '.join(facts)}]" if facts else cause


__all__ = [
    "EXPERTS",
    "LOST_WHILE_HOLDING",
    "EmbodimentPlanner",
    "ExpertFailure",
    "ExpertResult",
    "end_state_reason",
    "ensure_convex_collision_meshes",
    "get_expert",
    "run_expert",
]
