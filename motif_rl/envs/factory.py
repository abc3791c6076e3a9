"""``make_env``: one call from (robot, task) names to a TorchRL env."""

from __future__ import annotations

import gymnasium as gym
import torch

from motif_rl.assets import require_robot_assets
from motif_rl.embodiment import get_embodiment
from motif_rl.embodiment.data_only import require_simulator
from motif_rl.envs.maniskill_env import ManiSkillWrapper
from motif_rl.envs.render import is_vulkan_error, vulkan_error
from motif_rl.envs.spec import list_tasks, load_pair_spec
from motif_rl.envs.variants import variant_class
from motif_rl.quiet import quiet_third_party

OBS_MODES = {"state": "state_dict", "rgb": "rgb"}


def make_maniskill_env(
    robot: str,
    task: str,
    obs: str = "state",
    num_envs: int = 1,
    sim_backend: str = "auto",
    render_mode: str | None = None,
    reward_mode: str = "normalized_dense",
    **kwargs,
):
    """The raw ManiSkill env (``gym.make`` of the pair's variant), after input checks."""
    spec = get_embodiment(robot)
    require_simulator(spec)  # a data-only robot (imported dataset) has no ManiSkill agent
    if task not in list_tasks():
        raise KeyError(f"unknown task {task!r}; available tasks: {', '.join(list_tasks())}")
    if obs not in OBS_MODES:
        raise ValueError(f"unknown obs mode {obs!r}; choose one of {sorted(OBS_MODES)}")
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    require_robot_assets(spec)
    pair = load_pair_spec(robot, task)
    variant_class(robot, task)  # registers pair.gym_id
    if sim_backend == "auto":
        # GPU-parallel sim when CUDA is there and several envs are asked for; CPU otherwise.
        sim_backend = "physx_cuda" if (num_envs > 1 and torch.cuda.is_available()) else "physx_cpu"
    if num_envs > 1 and sim_backend == "physx_cpu":
        raise ValueError(
            "ManiSkill runs several envs in one process only on the GPU sim (physx_cuda); on CPU "
            "use num_envs=1 and torchrl's ParallelEnv or a multi-process collector"
        )
    quiet_third_party()
    if "render_backend" not in kwargs and not torch.cuda.is_available():
        kwargs["render_backend"] = "sapien_cpu"  # what ManiSkill falls back to, minus its warning
    try:
        return gym.make(
            pair.gym_id,
            obs_mode=OBS_MODES[obs],
            control_mode=spec.control_mode,
            num_envs=num_envs,
            sim_backend=sim_backend,
            render_mode=render_mode,
            reward_mode=reward_mode,
            max_episode_steps=pair.max_episode_steps,
            **kwargs,
        )
    except RuntimeError as err:
        if is_vulkan_error(err):
            raise vulkan_error(err) from err
        raise


def make_env(
    robot: str,
    task: str,
    obs: str = "state",
    num_envs: int = 1,
    device: str | torch.device | None = None,
    *,
    sim_backend: str = "auto",
    render_mode: str | None = None,
    reward_mode: str = "normalized_dense",
    ignore_terminations: bool = False,
    seed: int | None = None,
    episode_seeds=None,
    **kwargs,
) -> ManiSkillWrapper:
    """TorchRL env of one (robot, task) pair.

    Args:
        robot: registered robot name ("panda", "xarm6", "widowxai").
        task: task name ("PushCube", ...).
        obs: "state" (proprio + TCP + task state; the CPU default) or "rgb" (adds cameras).
        num_envs: parallel envs in one process (> 1 needs CUDA: ManiSkill's GPU sim).
        device: device of the output tensors (default: the sim's).
        render_mode: ManiSkill render mode, e.g. "rgb_array" for videos.
        reward_mode: ManiSkill reward mode ("normalized_dense", "dense", "sparse").
        ignore_terminations: keep stepping after success (see :class:`ManiSkillWrapper`).
        seed: seed of the first reset.
        episode_seeds: explicit seeds of the coming episodes, one per reset (evaluation).
    """
    env = make_maniskill_env(
        robot, task, obs, num_envs, sim_backend, render_mode, reward_mode, **kwargs
    )
    wrapped = ManiSkillWrapper(
        env,
        robot,
        task,
        ignore_terminations=ignore_terminations,
        device=device,
        episode_seeds=episode_seeds,
    )
    if seed is not None:
        wrapped.set_seed(seed)
    return wrapped
