"""A two-finger-gripper motion planner configured entirely from an :class:`EmbodimentSpec`.

It reuses ManiSkill's mplib planner set-up (``TwoFingerGripperMotionPlanningSolver``:
the mplib ``Planner`` on the robot's URDF/SRDF, base pose, velocity limits) and takes
everything robot-specific from the spec: the TCP link (mplib's move group), the TCP
axis that approaches the object, and the gripper's open/closed commands. The closing
axis is read off the robot (the line between its two finger links, in the TCP frame),
so experts only speak about world directions: *approach along -z, close along y*.

Experts call :meth:`move_to`, :meth:`open_gripper`, :meth:`close_gripper`; the
planner steps the env with joint-position actions ``[arm qpos (J_arm), gripper (1)]``,
stops the episode at the first success (:class:`EpisodeSucceeded`) and fails it on
truncation or when no plan exists (:class:`ExpertFailure`); :meth:`hold_after_success` can
then record the solved state held for a few more steps.
"""

from __future__ import annotations

import numpy as np
import sapien
from mani_skill.examples.motionplanning.two_finger_gripper.motionplanner import (
    TwoFingerGripperMotionPlanningSolver,
)
from transforms3d.quaternions import axangle2quat, qmult

from motif_rl.embodiment import EmbodimentSpec
from motif_rl.embodiment.spec import GRIP_FRACTION  # noqa: F401  (re-exported)
from motif_rl.experts.collision_meshes import ensure_convex_collision_meshes

AXES = "xyz"
DOWN = np.array([0.0, 0.0, -1.0])
# Tilts (rad) of a top-down approach towards "away from the base", tried in order when a
# pose is out of reach: a short arm (WidowX AI) cannot point straight down far or high up.
TILTS = tuple(np.radians([0.0, 15.0, 30.0, 45.0, 60.0]))
# The grasp command is the robot's ``EmbodimentSpec.grasp_command``: ``gripper_grasp`` when the
# spec gives one, else GRIP_FRACTION of the way from "closed" to "open" (see embodiment.spec).


class ExpertFailure(RuntimeError):
    """The expert could not finish the episode (no plan, or the episode ran out of steps)."""


class EpisodeSucceeded(Exception):  # noqa: N818  (control flow, not an error)
    """Raised by a step that reached the task's success: the demonstration ends there."""


def rotate_about(axis: np.ndarray, angle: float, pose: sapien.Pose) -> sapien.Pose:
    """``pose`` rotated by ``angle`` (rad) about the world-frame ``axis`` through its origin."""
    q = axangle2quat(np.asarray(axis, dtype=np.float64), angle)
    return sapien.Pose(pose.p, qmult(q, pose.q))


class EmbodimentPlanner(TwoFingerGripperMotionPlanningSolver):
    """mplib planner + gripper for any two-finger robot described by an :class:`EmbodimentSpec`.

    Args:
        env: a motif-rl ManiSkill env (``make_maniskill_env``), already reset; may be wrapped.
        embodiment: the robot's spec (default: the one the env variant was built for).
        joint_vel_limits / joint_acc_limits: fractions of the URDF limits used for timing.
        stop_on_success: end the episode (raise :class:`EpisodeSucceeded`) at the first success.
    """

    def __init__(
        self,
        env,
        embodiment: EmbodimentSpec | None = None,
        joint_vel_limits: float = 0.9,
        joint_acc_limits: float = 0.9,
        stop_on_success: bool = True,
    ):
        base = env.unwrapped
        self.embodiment = spec = embodiment or base.embodiment
        if base.control_mode != spec.control_mode:
            raise ValueError(
                f"expert for {spec.name} needs control_mode={spec.control_mode!r}, env uses "
                f"{base.control_mode!r}"
            )
        self.MOVE_GROUP = spec.tcp_link
        self.OPEN = spec.gripper_open
        self.CLOSED = spec.grasp_command
        self.stop_on_success = stop_on_success
        ensure_convex_collision_meshes(base.agent.urdf_path)
        super().__init__(
            env,
            debug=False,
            vis=False,
            base_pose=base.agent.robot.pose,
            visualize_target_grasp_pose=False,
            print_env_info=False,
            joint_vel_limits=joint_vel_limits,
            joint_acc_limits=joint_acc_limits,
        )
        self.approach_index = AXES.index(spec.approach_axis)
        self.closing_index = self._closing_axis_index()
        self.num_arm = spec.num_arm_joints
        self.arm_target = self.robot.get_qpos()[0, : self.num_arm].cpu().numpy()
        self.last_info: dict = {}

    # -- frames --------------------------------------------------------------------
    def _closing_axis_index(self) -> int:
        agent = self.base_env.agent
        tcp = agent.tcp.pose.sp.to_transformation_matrix()
        between = agent.finger1_link.pose.sp.p - agent.finger2_link.pose.sp.p
        index = int(np.argmax(np.abs(tcp[:3, :3].T @ between)))
        if index == self.approach_index:
            raise ValueError(f"{self.embodiment.name}: the fingers close along the approach axis")
        return index

    def tcp_axis(self, index: int) -> np.ndarray:
        """Current world direction of the TCP frame's axis ``index`` (0=x, 1=y, 2=z)."""
        return self.base_env.agent.tcp.pose.sp.to_transformation_matrix()[:3, index]

    @property
    def closing_direction(self) -> np.ndarray:
        """World direction the fingers close along right now."""
        return self.tcp_axis(self.closing_index)

    def grasp_pose(self, approaching, closing, center) -> sapien.Pose:
        """TCP pose whose approach axis is ``approaching`` and closing axis ``closing`` (world)."""
        a = np.asarray(approaching, dtype=np.float64)
        a = a / np.linalg.norm(a)
        c = np.asarray(closing, dtype=np.float64)
        c = c - (c @ a) * a
        c = c / np.linalg.norm(c)
        rot = np.zeros((3, 3))
        rot[:, self.approach_index], rot[:, self.closing_index] = a, c
        k = 3 - self.approach_index - self.closing_index
        rot[:, k] = np.cross(rot[:, (k + 1) % 3], rot[:, (k + 2) % 3])  # right-handed
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = rot, center
        return sapien.Pose(T)

    # -- stepping ------------------------------------------------------------------
    def _send(self, arm_qpos: np.ndarray) -> tuple[bool, dict]:
        """One env step towards ``arm_qpos`` (J_arm,) with the current gripper command;
        returns (truncated, info)."""
        self.arm_target = np.asarray(arm_qpos, dtype=np.float64)
        action = np.hstack([self.arm_target, self.gripper_state]).astype(np.float32)
        _, _, _, truncated, info = self.env.step(action)
        self.elapsed_steps += 1
        self.last_info = info
        return bool(truncated), info

    def _step(self, arm_qpos: np.ndarray):
        truncated, info = self._send(arm_qpos)
        if self.stop_on_success and bool(info["success"]):
            raise EpisodeSucceeded
        if truncated:
            raise ExpertFailure(f"episode truncated after {self.elapsed_steps} steps")
        return info

    def follow_path(self, result, refine_steps: int = 0):
        positions = result["position"]
        for i in range(len(positions) + refine_steps):
            self._step(positions[min(i, len(positions) - 1)])

    def _actuate_gripper(self, state: float, steps: int) -> None:
        self.gripper_state = state
        for _ in range(steps):
            self._step(self.arm_target)

    def open_gripper(self, t: int = 6, gripper_state: float | None = None):
        self._actuate_gripper(self.OPEN if gripper_state is None else gripper_state, t)

    def close_gripper(self, t: int = 6, gripper_state: float | None = None):
        self._actuate_gripper(self.CLOSED if gripper_state is None else gripper_state, t)

    def hold(self, steps: int) -> None:
        """Keep the current targets for ``steps`` steps (let the scene settle)."""
        for _ in range(steps):
            self._step(self.arm_target)

    def hold_after_success(self, steps: int) -> int:
        """After :class:`EpisodeSucceeded`: keep the last commanded targets (arm joints and
        gripper, so the same action) for ``steps`` more steps without stopping at success, so
        the demo shows the solved state held. Stops early, without failing, when the episode
        truncates. Returns the steps taken."""
        if steps < 0:
            raise ValueError(f"hold steps must be >= 0, got {steps}")
        for k in range(steps):
            truncated, _ = self._send(self.arm_target)
            if truncated:
                return k + 1
        return steps

    # -- planning ------------------------------------------------------------------
    def tilted(self, pose: sapien.Pose, tilt: float) -> sapien.Pose:
        """``pose`` rotated about its origin so its approach leans ``tilt`` rad away from the
        base."""
        radial = pose.p - self.base_pose.p
        radial[2] = 0.0
        if tilt == 0.0 or np.linalg.norm(radial) < 1e-6:
            return pose
        return rotate_about(np.cross(DOWN, radial / np.linalg.norm(radial)), tilt, pose)

    def plan(self, pose: sapien.Pose, method: str = "auto") -> dict | None:
        """A joint path to ``pose`` (world frame), or None. ``method``: screw, rrt, auto, or ik
        (only checks that an IK solution exists; returns ``{}``)."""
        target = np.concatenate([pose.p, pose.q])
        qpos = self.robot.get_qpos().cpu().numpy()[0]
        if method == "ik":
            status, _ = self.planner.IK(
                self.planner.transform_goal_to_wrt_base(target), qpos.copy()
            )
            return {} if status == "Success" else None
        step = self.base_env.control_timestep
        try:
            if method in ("screw", "auto"):
                result = self.planner.plan_screw(target, qpos.copy(), time_step=step)
                if result["status"] == "Success":
                    return result
            if method in ("rrt", "auto"):
                for _ in range(2):
                    result = self.planner.plan_qpos_to_pose(
                        target, qpos.copy(), time_step=step, planning_time=1, wrt_world=True
                    )
                    if result["status"] == "Success":
                        return result
        except RuntimeError:  # toppra: "Fail to parameterize path" on degenerate paths
            return None
        return None

    def move_to(
        self,
        pose: sapien.Pose,
        method: str = "auto",
        refine_steps: int = 0,
        what: str = "pose",
        tilt: bool = False,
    ) -> sapien.Pose:
        """Plan to ``pose`` and execute it; :class:`ExpertFailure` if no plan exists.

        ``tilt=True`` also accepts the pose tilted away from the base (:data:`TILTS`), for
        moves whose exact orientation does not matter. Returns the pose moved to.
        """
        for t in TILTS if tilt else (0.0,):
            target = self.tilted(pose, t)
            result = self.plan(target, method)
            if result is not None:
                self.follow_path(result, refine_steps=refine_steps)
                return target
        raise ExpertFailure(f"no {method} plan to the {what} {np.round(pose.p, 3).tolist()}")

    def reachable(self, pose: sapien.Pose, method: str = "screw") -> bool:
        """Whether a plan to ``pose`` exists from the current configuration (nothing moves)."""
        return self.plan(pose, method) is not None
