"""The ``grip force`` row of ``motif-rl envs check --deep``: squeezing a real cube.

A top-down grasp of PickCube's cube, then each gripper command held on it for
:data:`~motif_rl.experts.grasping.GRIP_STEPS` steps. Per command it measures

- the drive demand of every driven gripper joint, ``|k (target - q) - d q'|``, as a fraction
  of the joint's force limit (>= 1: the drive is saturated, it squeezes with its limit);
- how far the TCP moved while squeezing (a jaw that fights its limit drags the wrist).

FAIL: the expert's grasp command (``EmbodimentSpec.grasp_command``) moves the wrist (set
``gripper_grasp``). WARN: the wrist holds, but a command saturates its drive: by design on
some grippers (the xArm6's Robotiq drives a linkage at a 0.1 force limit), a sign of a
too-tight target on others.
"""

from __future__ import annotations

import numpy as np

from motif_rl.experts.contract import ContractCheck
from motif_rl.experts.grasping import GRIP_STEPS, SETTLE_STEPS, backed_off, top_down_grasp

# Wrist drift (m) while squeezing that fails the check (the grasp command row's threshold).
MAX_DRIFT = 0.01


def drive_load(agent, num_arm_joints: int) -> float:
    """Largest drive demand / force limit over the driven gripper joints (0 when none is)."""
    worst = 0.0
    for joint in agent.robot.active_joints[num_arm_joints:]:
        stiffness = float(joint.stiffness.reshape(-1)[0])
        limit = float(joint.force_limit.reshape(-1)[0])
        if stiffness <= 0 or limit <= 0:  # passive (mimic) joints
            continue
        demand = stiffness * float(joint.drive_target.reshape(-1)[0] - joint.qpos.reshape(-1)[0])
        demand -= float(joint.damping.reshape(-1)[0]) * float(joint.qvel.reshape(-1)[0])
        worst = max(worst, abs(demand) / limit)
    return worst


def check_grip_force(env, planner) -> ContractCheck:
    """Grasp ``env``'s cube (a PickCube env, reset) and squeeze it with the grasp and the
    closed command; one :class:`ContractCheck` row."""
    spec = planner.embodiment
    agent = env.unwrapped.agent
    grasp = top_down_grasp(planner, env.unwrapped.cube)
    planner.open_gripper(t=GRIP_STEPS)
    planner.move_to(backed_off(planner, grasp, 0.05), what="pre-grasp")
    planner.move_to(grasp, method="screw", what="grasp", refine_steps=SETTLE_STEPS)
    measured = {}
    for name, command in (("grasp", spec.grasp_command), ("closed", spec.gripper_closed)):
        before = agent.tcp.pose.sp.p.astype(np.float64)
        planner.close_gripper(t=GRIP_STEPS, gripper_state=command)
        drift = float(np.linalg.norm(agent.tcp.pose.sp.p - before))
        measured[name] = (command, drive_load(agent, spec.num_arm_joints), drift)
        planner.open_gripper(t=GRIP_STEPS)
    detail = "; ".join(
        f"{name} {command:.3f}: drive at {load:.2g} x its force limit"
        f"{' (saturated)' if load >= 1 else ''}, wrist drift {drift:.4f} m"
        for name, (command, load, drift) in measured.items()
    )
    ok = measured["grasp"][2] < MAX_DRIFT
    saturated = [name for name, (_, load, _) in measured.items() if load >= 1]
    if not ok:
        detail += " (the grasp drags the wrist: set EmbodimentSpec.gripper_grasp nearer open)"
    elif saturated:
        detail += (
            f" ({' and '.join(saturated)} saturate{'s' if len(saturated) == 1 else ''} the "
            "drive; fine while the wrist holds, else set EmbodimentSpec.gripper_grasp)"
        )
    return ContractCheck("grip force", ok, detail, warning=ok and bool(saturated))
