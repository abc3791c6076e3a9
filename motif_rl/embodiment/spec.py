"""The description of one robot (an *embodiment*): everything robot-specific in one place."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

Vec3 = tuple[float, float, float]
# Default grasp command as a fraction of the way from "closed" to "open": the PD target sits just
# inside the object instead of fully shut, so fingers don't fight the contact forever (a fully
# shut WidowX AI gripper keeps its wrist joints creeping and the robot never "static").
GRIP_FRACTION = 0.2


@dataclass(frozen=True)
class EmbodimentSpec:
    """One robot as motif-rl sees it. Frozen: build a new spec instead of editing one.

    Adding a robot means writing one of these (see docs/embodiments.md) plus its
    environment spec (``robots/<name>.yaml`` under ``env_dir`` or the library's ``envs/``).
    """

    # Registry key used everywhere (CLI, recipes, TensorDicts): e.g. "panda".
    name: str
    # ManiSkill agent uid that builds the robot: e.g. "panda", "xarm6_robotiq".
    robot_uid: str
    # ManiSkill asset download id of the robot's description, or None if it ships in the wheel.
    asset_id: str | None
    # Folder under ``$MS_ASSET_DIR/data`` that must exist for the robot to load ("" if bundled).
    asset_subdir: str
    # The robot's own joint-position controller: MOTIF's embodiment-specific action space.
    control_mode: str
    # Action dimension of ``control_mode`` (arm joints + 1 gripper command).
    action_dim: int
    # Number of joints in qpos (and qvel); proprioception is [qpos, qvel] (2 * num_joints).
    num_joints: int
    # Number of arm joints (the first ``num_arm_joints`` of the action are arm targets).
    num_arm_joints: int
    # Name of the link whose pose is the tool-centre point (TCP).
    tcp_link: str
    # TCP-frame axis that points from the gripper towards the object when grasping.
    approach_axis: str
    # Gripper command (last action entry) that opens the gripper fully.
    gripper_open: float
    # Gripper command that closes the gripper fully.
    gripper_closed: float
    # Robot base position in the world (metres); with ``base_orientation`` the robot faces +x.
    base_position: Vec3
    # Joint configuration at the start of every episode (qpos, ``num_joints`` values).
    rest_qpos: tuple[float, ...]
    # Std of Gaussian noise added to the arm joints of ``rest_qpos`` at reset (rad).
    rest_qpos_noise: float
    # Lower corner of the reachable tabletop workspace, in the base frame (metres).
    workspace_low: Vec3
    # Upper corner of the reachable tabletop workspace, in the base frame (metres).
    workspace_high: Vec3
    # Human-readable label for tables and plots.
    display_name: str = ""
    # Names of wrist-mounted cameras the agent carries (empty when it has none).
    wrist_cameras: tuple[str, ...] = field(default_factory=tuple)
    # Base orientation in the world, quaternion (w, x, y, z): turns the agent's own base frame
    # so that the arm faces +x (identity when the agent already does).
    base_orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    # Gripper command the experts grasp with; None = ``gripper_closed`` moved
    # ``GRIP_FRACTION`` of the way towards ``gripper_open`` (a PD target just inside the
    # object). Set it for a gripper that saturates its force limit there (a revolute jaw).
    gripper_grasp: float | None = None
    # Folder with this robot's env specs: ``robots/<name>.yaml`` and optional per-task
    # overrides ``tasks/<Task>.yaml`` (``robots: {<name>: ...}``), layered on top of the
    # library's ``envs/`` (docs/embodiments.md). "" = the robot's YAML lives in ``envs/``.
    env_dir: str = ""

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("_", "").isalnum():
            raise ValueError(f"embodiment name must be alphanumeric/underscore, got {self.name!r}")
        if self.action_dim != self.num_arm_joints + 1:
            raise ValueError(
                f"{self.name}: action_dim={self.action_dim} must be num_arm_joints + 1 gripper "
                f"= {self.num_arm_joints + 1}"
            )
        if len(self.rest_qpos) != self.num_joints:
            raise ValueError(
                f"{self.name}: rest_qpos has {len(self.rest_qpos)} values, expected num_joints="
                f"{self.num_joints}"
            )
        if self.approach_axis not in ("x", "y", "z"):
            raise ValueError(
                f"{self.name}: approach_axis must be x, y or z, got {self.approach_axis!r}"
            )
        if self.gripper_open == self.gripper_closed:
            raise ValueError(f"{self.name}: gripper_open and gripper_closed must differ")
        if any(lo >= hi for lo, hi in zip(self.workspace_low, self.workspace_high)):
            raise ValueError(
                f"{self.name}: workspace_low {self.workspace_low} must be below workspace_high "
                f"{self.workspace_high} on every axis"
            )
        if self.rest_qpos_noise < 0:
            raise ValueError(f"{self.name}: rest_qpos_noise must be >= 0")
        if len(self.base_orientation) != 4 or not math.isclose(
            math.hypot(*self.base_orientation), 1.0, abs_tol=1e-3
        ):
            raise ValueError(
                f"{self.name}: base_orientation must be a unit quaternion (w, x, y, z), got "
                f"{self.base_orientation}"
            )
        if self.gripper_grasp is not None:
            lo, hi = sorted((self.gripper_open, self.gripper_closed))
            if not lo <= self.gripper_grasp <= hi:
                raise ValueError(
                    f"{self.name}: gripper_grasp={self.gripper_grasp} must lie between "
                    f"gripper_closed={self.gripper_closed} and gripper_open={self.gripper_open}"
                )
        if not self.display_name:
            object.__setattr__(self, "display_name", self.name)

    @property
    def grasp_command(self) -> float:
        """Gripper command the experts grasp with (``gripper_grasp`` or the default fraction)."""
        if self.gripper_grasp is not None:
            return self.gripper_grasp
        return self.gripper_closed + GRIP_FRACTION * (self.gripper_open - self.gripper_closed)

    @property
    def proprio_dim(self) -> int:
        """Dimension of the proprioception vector [qpos, qvel]."""
        return 2 * self.num_joints

    @property
    def workspace_scale(self) -> float:
        """Length (m) that KTC divides positions by: the diagonal of the workspace box."""
        return math.dist(self.workspace_low, self.workspace_high)
