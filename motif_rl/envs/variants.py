"""Per-(robot, task) ManiSkill task variants built from the declarative specs.

Each variant subclasses the upstream ManiSkill task and changes only what the spec
says: the robot and its base pose, the layout of the task's actors, task attributes,
cameras, and the robot's rest pose. It also adds motif-rl's observations to the
``extra`` dict, so ManiSkill's own recorder stores them in trajectory files:

- ``motif_tcp_pose`` (B, 7): TCP pose [x, y, z, qw, qx, qy, qz] in the robot base frame.
- ``motif_task_state`` (B, E, 7): poses of the spec's entities in the base frame, E =
  :data:`~motif_rl.envs.spec.MAX_TASK_ENTITIES`, zero rows past the task's entities.
"""

from __future__ import annotations

from functools import cache

import sapien
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.registration import REGISTERED_ENVS, register_env
from mani_skill.utils.structs.pose import Pose

from motif_rl.embodiment import EmbodimentSpec, get_embodiment
from motif_rl.envs import agents as _agents  # noqa: F401  (registers motif-rl's agents)
from motif_rl.envs.spec import MAX_TASK_ENTITIES, Layout, PairSpec, load_pair_spec
from motif_rl.geometry import poses_in_frame


def _layout_pose(layout: Layout, pose: Pose, scale_z: bool) -> Pose:
    """Move a pose by the layout: xy -> center + scale * xy (z scaled for cameras)."""
    p = pose.p.clone()
    p[..., :2] = p[..., :2] * layout.scale + torch.tensor(
        layout.center, dtype=p.dtype, device=p.device
    )
    if scale_z:
        p[..., 2] = p[..., 2] * layout.scale
    return Pose.create_from_pq(p=p, q=pose.q)


class _LayoutSetPose:
    """Stands in for ``actor.set_pose`` while upstream's episode init runs.

    Upstream writes poses sampled around the origin; passing them through the layout on
    the way in works on CPU and GPU sims alike (reading poses back on GPU before a sim
    step is not reliable).
    """

    def __init__(self, set_pose, layout: Layout):
        self._set_pose, self._layout = set_pose, layout

    def __call__(self, pose):
        if not isinstance(pose, Pose):
            pose = Pose.create(pose)
        self._set_pose(_layout_pose(self._layout, pose, scale_z=False))


def base_pose(spec: EmbodimentSpec) -> sapien.Pose:
    """World pose of the robot base: ``base_position`` + ``base_orientation`` (faces +x)."""
    return sapien.Pose(p=list(spec.base_position), q=list(spec.base_orientation))


class MotifTaskMixin:
    """Spec-driven changes on top of an upstream ManiSkill tabletop task."""

    pair_spec: PairSpec
    embodiment: EmbodimentSpec

    def __init__(self, *args, robot_uids=None, **kwargs):
        if robot_uids not in (None, self.embodiment.robot_uid):
            raise ValueError(
                f"{self.pair_spec.gym_id} is built for robot_uids={self.embodiment.robot_uid!r}, "
                f"got {robot_uids!r}"
            )
        super().__init__(*args, robot_uids=self.embodiment.robot_uid, **kwargs)

    # -- scene ---------------------------------------------------------------------
    def _load_agent(self, options: dict):
        # Attributes first: upstream reads them while building the scene and cameras.
        for name, value in self.pair_spec.attrs.items():
            setattr(self, name, tuple(value) if isinstance(value, list) else value)
        BaseEnv._load_agent(self, options, base_pose(self.embodiment))

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        layout = self.pair_spec.layout
        actors = [getattr(self, name) for name in self.pair_spec.entities]
        if not layout.is_identity:
            for actor in actors:
                actor.set_pose = _LayoutSetPose(actor.set_pose, layout)
        try:
            super()._initialize_episode(env_idx, options)
        finally:
            for actor in actors:
                actor.__dict__.pop("set_pose", None)
        self._reset_robot(env_idx)

    def _reset_robot(self, env_idx: torch.Tensor) -> None:
        """Rest pose + Gaussian arm-joint noise, base at the spec's position."""
        spec = self.embodiment
        with torch.device(self.device):
            b = len(env_idx)
            qpos = torch.tensor(spec.rest_qpos, dtype=torch.float32).repeat(b, 1)
            noise = torch.randn(b, spec.num_arm_joints) * spec.rest_qpos_noise
            qpos[:, : spec.num_arm_joints] += noise
            self.agent.reset(qpos)
            self.agent.robot.set_pose(base_pose(spec))
        # The base never moves during an episode: observations reuse its pose.
        self._motif_base_pose = self.agent.robot.pose.raw_pose.clone()

    # -- cameras -------------------------------------------------------------------
    def _place_cameras(self, configs):
        configs = configs if isinstance(configs, (list, tuple)) else [configs]
        out, layout = [], self.pair_spec.layout
        for cfg in configs:
            if cfg.uid in self.pair_spec.cameras:
                continue  # replaced by the spec below
            if not layout.is_identity:
                cfg.pose = _layout_pose(layout, Pose.create(cfg.pose), scale_z=True)
            out.append(cfg)
        return out

    def _spec_camera(self, uid: str):
        cam = self.pair_spec.cameras[uid]
        pose = sapien_utils.look_at(eye=list(cam.eye), target=list(cam.target))
        mount = self.agent.tcp if cam.mount == "tcp" else None
        return CameraConfig(uid, pose, cam.width, cam.height, cam.fov, 0.01, 100, mount=mount)

    @property
    def _default_sensor_configs(self):
        configs = self._place_cameras(super()._default_sensor_configs)
        return configs + [
            self._spec_camera(u) for u in self.pair_spec.cameras if u != "render_camera"
        ]

    @property
    def _default_human_render_camera_configs(self):
        configs = self._place_cameras(super()._default_human_render_camera_configs)
        if "render_camera" in self.pair_spec.cameras:
            configs.append(self._spec_camera("render_camera"))
        return configs

    # -- observations --------------------------------------------------------------
    def _get_obs_extra(self, info: dict):
        obs = super()._get_obs_extra(info)
        world = torch.stack(
            [self.agent.tcp.pose.raw_pose]
            + [getattr(self, n).pose.raw_pose for n in self.pair_spec.entities],
            dim=1,
        )  # (B, 1 + n_entities, 7)
        local = poses_in_frame(world, self._motif_base_pose)
        obs["motif_tcp_pose"] = local[:, 0]
        state = local.new_zeros(local.shape[0], MAX_TASK_ENTITIES, 7)
        state[:, : local.shape[1] - 1] = local[:, 1:]
        obs["motif_task_state"] = state
        return obs


class GripperOpennessMixin:
    """The opening of the last two (finger) joints as a fraction of their range.

    Upstream's "ungrasp" terms divide those joints' positions by twice the last joint's upper
    limit ("hard-coded with panda"). On the xArm6 that limit is 0 (its inner finger joints
    range over [-0.876, 0], open at 0), so the reward became -inf / nan. Openness
    (q - low) / (high - low) equals upstream's term on the Panda (low = 0) and is open = 1 on
    all three robots.
    """

    def _gripper_openness(self) -> torch.Tensor:
        """(B,) mean opening of the last two joints in [0, 1] (1 = at their upper limits)."""
        limits = self.agent.robot.get_qlimits()[0, -2:].to(self.device)  # (2, [low, high])
        q = self.agent.robot.get_qpos()[:, -2:]
        return ((q - limits[:, 0]) / (limits[:, 1] - limits[:, 0])).mean(dim=1)


class StackCubeRewardMixin(GripperOpennessMixin):
    """StackCube's dense reward with the ungrasp term of :class:`GripperOpennessMixin`: it was
    -inf / nan on the xArm6 whenever cube A sat on cube B while grasped. Everything else is
    upstream's reward (called, not copied)."""

    def compute_dense_reward(self, obs, action, info: dict):
        # Upstream's reward, with only the rows its ungrasp term reaches recomputed (cube A on
        # cube B, not yet a success: success rows stay at upstream's 8).
        reward = super().compute_dense_reward(obs, action, info)
        rows = info["is_cubeA_on_cubeB"] & ~info["success"]
        ungrasp_reward = self._gripper_openness()
        ungrasp_reward[~info["is_cubeA_grasped"]] = 1.0
        v = torch.linalg.norm(self.cubeA.linear_velocity, axis=1)
        av = torch.linalg.norm(self.cubeA.angular_velocity, axis=1)
        static_reward = 1 - torch.tanh(v * 10 + av)
        reward[rows] = (6 + (ungrasp_reward + static_reward) / 2.0)[rows]
        return reward


class PlaceSphereRewardMixin(GripperOpennessMixin):
    """PlaceSphere's dense reward with the ungrasp term of :class:`GripperOpennessMixin`: it
    was -inf on the xArm6 whenever the sphere sat on the bin while grasped (an evaluation of
    xarm6/PlaceSphere crashed on it). Everything else is upstream's reward (called, not
    copied)."""

    def compute_dense_reward(self, obs, action, info: dict):
        # Upstream's reward, with only the rows its ungrasp term reaches recomputed (sphere on
        # the bin, not yet a success: success rows stay at upstream's 13).
        reward = super().compute_dense_reward(obs, action, info)
        rows = info["is_obj_on_bin"] & ~info["success"]
        ungrasp_reward = self._gripper_openness()
        ungrasp_reward[~info["is_obj_grasped"]] = 16.0  # upstream's bonus once released
        v = torch.linalg.norm(self.obj.linear_velocity, axis=1)
        av = torch.linalg.norm(self.obj.angular_velocity, axis=1)
        static_reward = 1 - torch.tanh(v * 10 + av)
        robot_static_reward = self.agent.is_static(0.2).float()
        reward[rows] = (6 + (ungrasp_reward + static_reward + robot_static_reward) / 3.0)[rows]
        return reward


# Upstream tasks whose reward needs an embodiment-agnostic fix, and the mixin that fixes it.
REWARD_FIXES = {
    "StackCube-v1": StackCubeRewardMixin,
    "PlaceSphere-v1": PlaceSphereRewardMixin,
}


@cache
def variant_class(robot: str, task: str) -> type[BaseEnv]:
    """The ManiSkill env class of one pair, registered with gymnasium as ``spec.gym_id``."""
    spec = load_pair_spec(robot, task)
    embodiment = get_embodiment(robot)
    upstream = REGISTERED_ENVS.get(spec.upstream_env_id)
    if upstream is None:
        raise KeyError(
            f"envs/tasks/{task}.yaml names unknown ManiSkill env {spec.upstream_env_id!r}"
        )
    cls = type(
        f"Motif{task}_{robot}",
        (
            MotifTaskMixin,
            *([REWARD_FIXES[spec.upstream_env_id]] if spec.upstream_env_id in REWARD_FIXES else []),
            upstream.cls,
        ),
        {
            "pair_spec": spec,
            "embodiment": embodiment,
            "SUPPORTED_ROBOTS": [embodiment.robot_uid],
            "__doc__": (
                f"{task} for {embodiment.display_name} "
                f"(motif-rl variant of {spec.upstream_env_id})."
            ),
        },
    )
    if spec.gym_id not in REGISTERED_ENVS:
        register_env(spec.gym_id, max_episode_steps=spec.max_episode_steps)(cls)
    return cls
