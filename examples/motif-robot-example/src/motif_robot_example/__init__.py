"""An example motif-rl robot plugin: registers ``example_panda`` when imported.

The robot is ManiSkill's Panda agent (``robot_uid="panda"``) under a new name, with its own env
specs next to this file (``envs/robots/example_panda.yaml`` and a per-task override in
``envs/tasks/PushCube.yaml``). A robot ManiSkill does not ship would also define and register
its agent here (a ``BaseAgent`` subclass with ``@register_agent``) before the spec below.
"""

import math
from pathlib import Path

from motif_rl.embodiment import EmbodimentSpec, register_embodiment

EXAMPLE_PANDA = register_embodiment(
    EmbodimentSpec(
        name="example_panda",
        display_name="Example Panda",
        robot_uid="panda",  # a registered ManiSkill agent
        asset_id=None,  # ships in the ManiSkill wheel (else: its download id)
        asset_subdir="",
        control_mode="pd_joint_pos",
        action_dim=8,  # 7 arm joints + 1 gripper command
        num_joints=9,
        num_arm_joints=7,
        tcp_link="panda_hand_tcp",
        approach_axis="z",
        gripper_open=1.0,
        gripper_closed=-1.0,
        base_position=(-0.615, 0.0, 0.0),
        base_orientation=(1.0, 0.0, 0.0, 0.0),  # the agent already faces +x
        rest_qpos=(0.0, math.pi / 8, 0.0, -math.pi * 5 / 8, 0.0, math.pi * 3 / 4, math.pi / 4)
        + (0.04, 0.04),
        rest_qpos_noise=0.02,
        workspace_low=(0.25, -0.45, 0.0),
        workspace_high=(0.85, 0.45, 0.6),
        env_dir=str(Path(__file__).parent / "envs"),  # robots/<name>.yaml + task overrides
    )
)
