"""ManiSkill agents that motif-rl adds on top of upstream's robots.

Upstream's WidowX AI lists ``left_carriage_joint`` among its *arm* joints and again as
its gripper, so its ``pd_joint_pos`` is 8-D with the gripper commanded twice. MOTIF
needs each robot's clean joint-position action space (arm joints + one gripper
command), so :class:`WidowXAIMotif` removes the carriage from the arm group: 7-D.
"""

from __future__ import annotations

import numpy as np
import sapien
from mani_skill.agents.base_agent import Keyframe
from mani_skill.agents.registration import register_agent
from mani_skill.agents.robots.widowxai.widowxai import WidowXAI


@register_agent(asset_download_ids=["widowxai"])
class WidowXAIMotif(WidowXAI):
    """WidowX AI with a 6-joint arm controller and a 1-D gripper (``pd_joint_pos`` is 7-D)."""

    uid = "widowxai_motif"
    arm_joint_names = ["joint_0", "joint_1", "joint_2", "joint_3", "joint_4", "joint_5"]
    keyframes = dict(
        rest=Keyframe(
            qpos=np.array([0.0, 1.38, 1.04, -1.26, 0.0, 0.0, 0.026, 0.026]),
            pose=sapien.Pose(),
        )
    )
