"""The three robots of the paper's simulation benchmark (Panda, xArm6, WidowX AI).

Values come from the ManiSkill 3.0.1 agents; base positions match upstream's tabletop
tasks. Workspaces are the tabletop boxes, in the base frame, that each robot's task
layouts (``envs/``) use; they set the KTC scale.
"""

from __future__ import annotations

import math

from motif_rl.embodiment.registry import register_embodiment
from motif_rl.embodiment.spec import EmbodimentSpec

PANDA = register_embodiment(
    EmbodimentSpec(
        name="panda",
        display_name="Panda",
        robot_uid="panda",
        asset_id=None,
        asset_subdir="",
        control_mode="pd_joint_pos",
        action_dim=8,
        num_joints=9,
        num_arm_joints=7,
        tcp_link="panda_hand_tcp",
        approach_axis="z",
        gripper_open=1.0,
        gripper_closed=-1.0,
        base_position=(-0.615, 0.0, 0.0),
        rest_qpos=(
            0.0,
            math.pi / 8,
            0.0,
            -math.pi * 5 / 8,
            0.0,
            math.pi * 3 / 4,
            math.pi / 4,
            0.04,
            0.04,
        ),
        rest_qpos_noise=0.02,
        workspace_low=(0.25, -0.45, 0.0),
        workspace_high=(0.85, 0.45, 0.6),
    )
)

XARM6 = register_embodiment(
    EmbodimentSpec(
        name="xarm6",
        display_name="xArm6",
        robot_uid="xarm6_robotiq",
        asset_id="xarm6",
        asset_subdir="robots/xarm6",
        control_mode="pd_joint_pos",
        action_dim=7,
        num_joints=12,
        num_arm_joints=6,
        tcp_link="eef",
        approach_axis="z",
        gripper_open=0.0,
        gripper_closed=0.81,
        base_position=(-0.522, 0.0, 0.0),
        rest_qpos=(0.0, 0.22, -1.23, 0.0, 1.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        rest_qpos_noise=0.02,
        workspace_low=(0.2, -0.4, 0.0),
        workspace_high=(0.7, 0.4, 0.55),
    )
)

WIDOWXAI = register_embodiment(
    EmbodimentSpec(
        name="widowxai",
        display_name="WidowX AI",
        # Our own agent (motif_rl.envs.agents): upstream's pd_joint_pos is 8-D.
        robot_uid="widowxai_motif",
        asset_id="widowxai",
        asset_subdir="robots/widowxai",
        control_mode="pd_joint_pos",
        action_dim=7,
        num_joints=8,
        num_arm_joints=6,
        tcp_link="ee_gripper_link",
        approach_axis="x",
        gripper_open=1.0,
        gripper_closed=-1.0,
        base_position=(-0.615, 0.0, 0.0),
        rest_qpos=(0.0, 1.38, 1.04, -1.26, 0.0, 0.0, 0.026, 0.026),
        rest_qpos_noise=0.02,
        workspace_low=(0.15, -0.3, 0.0),
        workspace_high=(0.55, 0.3, 0.45),
    )
)
