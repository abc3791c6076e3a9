"""``motif-rl envs check --deep``: does a robot's ManiSkill agent meet what motif-rl needs?

The agent contract (docs/embodiments.md, "The agent contract"), checked in the simulator:

    tcp link        ``agent.tcp`` is the spec's ``tcp_link`` (the planner's move group)
    tcp moves       moving the arm joints moves the TCP
    approach axis   the spec's ``approach_axis`` points from the wrist out through the TCP
    fingers close   ``agent.finger1_link`` / ``finger2_link`` exist, and the closed command
                    brings them together (across the approach axis)
    grasp command   the expert's grasp command (``EmbodimentSpec.grasp_command``) moves the
                    fingers and keeps the wrist still (a saturated jaw drags the wrist)
    workspace       IK solutions at the corners of the workspace box (top-down or tilted)
    grip force      on a real grasp of the cube, the grasp and closed commands' drive load
                    against the joint force limit, and the wrist drift (experts/grip_force.py)

Each check is one :class:`ContractCheck` row; one failing row means experts will fail too.
"""

from __future__ import annotations

import itertools
import traceback
from dataclasses import dataclass

import numpy as np

AXES = "xyz"


@dataclass
class ContractCheck:
    """One row of ``envs check --deep``."""

    name: str
    ok: bool
    detail: str = ""
    # a doubt that does not fail the check (printed as WARN)
    warning: bool = False


def _positions(link) -> np.ndarray:
    return link.pose.sp.p.astype(np.float64)


def _step_gripper(env, planner, command: float, steps: int) -> None:
    arm = planner.robot.get_qpos()[0, : planner.num_arm].cpu().numpy()
    for _ in range(steps):
        env.step(np.hstack([arm, command]).astype(np.float32))


def check_agent_contract(robot: str, task: str = "PickCube", seed: int = 0) -> list[ContractCheck]:
    """Build ``robot``'s ``task`` env and check the agent contract; one row per check."""
    from motif_rl.embodiment import get_embodiment
    from motif_rl.envs import make_maniskill_env
    from motif_rl.experts.planner import DOWN, TILTS, EmbodimentPlanner

    spec = get_embodiment(robot)
    rows: list[ContractCheck] = []
    env = None
    try:
        env = make_maniskill_env(robot, task)
        env.reset(seed=seed)
        agent = env.unwrapped.agent
        links = {link.name: link for link in agent.robot.get_links()}
        tcp = getattr(agent, "tcp", None)
        tcp_name = getattr(tcp, "name", None)
        rows.append(
            ContractCheck(
                "tcp link",
                tcp is not None and tcp_name == spec.tcp_link and spec.tcp_link in links,
                f"agent.tcp={tcp_name!r}, spec.tcp_link={spec.tcp_link!r}"
                + ("" if spec.tcp_link in links else " (no such link in the URDF)"),
            )
        )
        if tcp is None:
            return rows
        # TCP moves with the arm.
        q0 = agent.robot.get_qpos().clone()
        p0 = _positions(tcp)
        q1 = q0.clone()
        q1[:, : spec.num_arm_joints] += 0.15
        agent.robot.set_qpos(q1)
        moved = float(np.linalg.norm(_positions(tcp) - p0))
        agent.robot.set_qpos(q0)
        rows.append(ContractCheck("tcp moves", moved > 0.01, f"{moved:.3f} m for +0.15 rad"))
        # Approach axis: from the link of the last arm joint out through the TCP.
        joint = agent.robot.active_joints[spec.num_arm_joints - 1]
        wrist = _positions(joint.child_link)
        rot = tcp.pose.sp.to_transformation_matrix()[:3, :3]
        out = rot.T @ (_positions(tcp) - wrist)
        k = AXES.index(spec.approach_axis)
        share = float(out[k] / (np.linalg.norm(out) + 1e-9))
        best = AXES[int(np.argmax(out))]
        rows.append(
            ContractCheck(
                "approach axis",
                share > 0.5,
                f"wrist->TCP in the TCP frame {np.round(out, 3).tolist()}: "
                f"+{spec.approach_axis} share {share:.2f} (largest: +{best})",
            )
        )
        fingers = [getattr(agent, n, None) for n in ("finger1_link", "finger2_link")]
        if None in fingers:
            rows.append(ContractCheck("fingers close", False, "agent has no finger1/2_link"))
            return rows
        planner = EmbodimentPlanner(env, stop_on_success=False)
        _step_gripper(env, planner, spec.gripper_open, 15)
        d_open = float(np.linalg.norm(_positions(fingers[0]) - _positions(fingers[1])))
        _step_gripper(env, planner, spec.gripper_closed, 20)
        d_closed = float(np.linalg.norm(_positions(fingers[0]) - _positions(fingers[1])))
        rows.append(
            ContractCheck(
                "fingers close",
                d_closed < d_open - 0.005 and planner.closing_index != planner.approach_index,
                f"finger origins {d_open:.3f} m apart open, {d_closed:.3f} m closed; closing "
                f"axis {AXES[planner.closing_index]}",
            )
        )
        # Grasp command: fingers move towards closed, the wrist stays put.
        _step_gripper(env, planner, spec.gripper_open, 15)
        tcp_before = _positions(tcp)
        _step_gripper(env, planner, spec.grasp_command, 20)
        d_grasp = float(np.linalg.norm(_positions(fingers[0]) - _positions(fingers[1])))
        drift = float(np.linalg.norm(_positions(tcp) - tcp_before))
        rows.append(
            ContractCheck(
                "grasp command",
                d_grasp < d_open - 0.003 and drift < 0.01,
                f"command {spec.grasp_command:.3f}: fingers {d_grasp:.3f} m apart, wrist drift "
                f"{drift:.3f} m (set EmbodimentSpec.gripper_grasp if it saturates)",
            )
        )
        # Workspace corners (world = base position + base-frame box, world-aligned axes).
        base = np.asarray(spec.base_position)

        def reachable(point) -> bool:
            c = base + np.asarray(point, dtype=np.float64)
            c[2] = max(c[2], 0.02)  # a grasp at table height, not inside the table
            straight = planner.grasp_pose(DOWN, planner.closing_direction, c)
            return any(planner.reachable(planner.tilted(straight, t), "ik") for t in TILTS)

        lo, hi = np.asarray(spec.workspace_low), np.asarray(spec.workspace_high)
        centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]  # where objects sit
        corners = list(itertools.product(*zip(spec.workspace_low, spec.workspace_high)))
        misses = [np.round(c, 2).tolist() for c in corners if not reachable(c)]
        centre_ok = reachable(centre)
        rows.append(
            ContractCheck(
                "workspace",
                centre_ok,
                (
                    "table centre of the box reachable"
                    if centre_ok
                    else "NO IK at the box's "
                    f"table centre {np.round(centre, 2).tolist()} (base frame): move the box"
                )
                + f"; {len(corners) - len(misses)}/{len(corners)} corners have an IK solution"
                + (f", none at {misses}" if misses else ""),
                warning=bool(misses),
            )
        )
        from motif_rl.experts.grip_force import check_grip_force

        rows.append(check_grip_force(env, planner))  # last: it moves the arm
    except Exception as err:  # a row, not a crash: say what broke
        rows.append(
            ContractCheck("env", False, f"{type(err).__name__}: {err}\n{traceback.format_exc(3)}")
        )
    finally:
        if env is not None:
            env.close()
    return rows


def format_contract(robot: str, rows: list[ContractCheck]) -> str:
    lines = [f"{robot} agent contract:"]
    for r in rows:
        status = "FAIL" if not r.ok else ("WARN" if r.warning else "OK  ")
        lines.append(f"  {r.name:<14} {status}  {r.detail}")
    return "\n".join(lines)
