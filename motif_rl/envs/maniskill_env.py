"""TorchRL wrapper around a motif-rl ManiSkill task variant.

TorchRL has no ManiSkill wrapper (pytorch/rl#2736) and its ``GymWrapper`` mis-reads
ManiSkill's batched observations, so this is an :class:`~torchrl.envs.EnvBase` of its
own, shaped after torchrl's ``IsaacLabWrapper``: specs built once from the env,
batched torch tensors in and out, partial resets through the ``"_reset"`` mask. It keeps
a leading batch dimension even for one env (``batch_size=[num_envs]``).

The output TensorDict holds (see :mod:`motif_rl.keys`)::

    proprio (B, 2J)  tcp_pose (B, 7)  task_state (B, E, 7)  task_state_mask (B, E)
    robot_id / task_id / instruction_id / episode_seed (B,)
    success / success_once (B, 1)     [rgb_base / rgb_wrist (B, H, W, 3) with obs="rgb"]
    reward (B, 1)  done / terminated / truncated (B, 1)
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from motif_rl import keys
from motif_rl.embodiment import get_embodiment, list_embodiments, robot_index
from motif_rl.envs.spec import MAX_TASK_ENTITIES, instruction_index, list_tasks, load_pair_spec

_CAMERA_KEYS = {"base_camera": keys.RGB_BASE, "wrist_camera": keys.RGB_WRIST}


class ManiSkillWrapper(EnvBase):
    """TorchRL env for one (robot, task) pair.

    Args:
        env: a ManiSkill env made from the pair's variant (``gym.make(spec.gym_id, ...)``),
            with ``obs_mode="state_dict"`` (or ``"rgb"`` for camera observations).
        robot: registered robot name.
        task: task name.
        ignore_terminations: if True, success does not end the episode (it runs to the
            time limit, so ``success_at_end`` can be measured); ``success_once`` records
            whether it was solved on the way.
        device: device of the output tensors (defaults to the sim's device).
        episode_seeds: seeds of the coming episodes, consumed one per env reset in order
            (evaluation uses this to run exactly the seeds it reports); once they run out,
            ManiSkill's own seeded RNG draws the next episodes.

    Examples:
        >>> from motif_rl.envs import make_env
        >>> env = make_env("panda", "PushCube")
        >>> td = env.rollout(10)
        >>> td["next", "success_once"].shape
        torch.Size([1, 10, 1])
    """

    def __init__(
        self,
        env,
        robot: str,
        task: str,
        *,
        ignore_terminations: bool = False,
        device=None,
        episode_seeds=None,
    ):
        self._env = env
        self.robot, self.task = robot, task
        self.embodiment = get_embodiment(robot)
        self.pair_spec = load_pair_spec(robot, task)
        self.ignore_terminations = ignore_terminations
        base = env.unwrapped
        self.num_envs = base.num_envs
        self._sim_device = torch.device(base.device)
        self.use_rgb = "rgb" in base.obs_mode
        super().__init__(device=device or self._sim_device, batch_size=torch.Size([self.num_envs]))
        self._make_specs()
        B, dev = self.num_envs, self.device
        self._robot_id = torch.full((B,), robot_index(robot), dtype=torch.int64, device=dev)
        self._task_id = torch.full((B,), list_tasks().index(task), dtype=torch.int64, device=dev)
        self._instruction_id = torch.full(
            (B,), instruction_index(task), dtype=torch.int64, device=dev
        )
        mask = torch.zeros(B, MAX_TASK_ENTITIES, dtype=torch.bool, device=dev)
        mask[:, : len(self.pair_spec.entities)] = True
        self._entity_mask = mask
        self._success_once = torch.zeros(B, 1, dtype=torch.bool, device=dev)
        self._pending_seed: int | None = None
        self._episode_seeds = [int(s) for s in (episode_seeds or ())]

    @property
    def instruction(self) -> str:
        return self.pair_spec.instruction

    @property
    def maniskill_env(self):
        """The ManiSkill env (unwrapped ``BaseEnv``): scene, agent, rendering."""
        return self._env.unwrapped

    # -- specs ---------------------------------------------------------------------
    def _make_specs(self) -> None:
        B, dev, spec = self.num_envs, self.device, self.embodiment
        space = self._env.unwrapped.single_action_space
        obs = {
            keys.PROPRIO: Unbounded((B, spec.proprio_dim), device=dev),
            keys.TCP_POSE: Unbounded((B, 7), device=dev),
            keys.TASK_STATE: Unbounded((B, MAX_TASK_ENTITIES, 7), device=dev),
            keys.TASK_STATE_MASK: Categorical(
                2, (B, MAX_TASK_ENTITIES), dtype=torch.bool, device=dev
            ),
            keys.ROBOT_ID: Categorical(
                len(list_embodiments()), (B,), dtype=torch.int64, device=dev
            ),
            keys.TASK_ID: Categorical(len(list_tasks()), (B,), dtype=torch.int64, device=dev),
            keys.INSTRUCTION_ID: Categorical(
                len(list_tasks()), (B,), dtype=torch.int64, device=dev
            ),
            keys.EPISODE_SEED: Unbounded((B,), dtype=torch.int64, device=dev),
            keys.SUCCESS: Categorical(2, (B, 1), dtype=torch.bool, device=dev),
            keys.SUCCESS_ONCE: Categorical(2, (B, 1), dtype=torch.bool, device=dev),
        }
        if self.use_rgb:
            for uid, cam in self._env.unwrapped._sensor_configs.items():
                if uid in _CAMERA_KEYS:
                    obs[_CAMERA_KEYS[uid]] = Bounded(
                        0, 255, (B, cam.height, cam.width, 3), dtype=torch.uint8, device=dev
                    )
        self.observation_spec = Composite(obs, shape=(B,), device=dev)
        if space.shape != (spec.action_dim,):
            raise ValueError(
                f"{self.robot}: ManiSkill action space {space.shape} does not match the embodiment "
                f"spec's action_dim={spec.action_dim} ({spec.control_mode})"
            )
        self.action_spec = Bounded(
            torch.as_tensor(space.low, device=dev).expand(B, -1).clone(),
            torch.as_tensor(space.high, device=dev).expand(B, -1).clone(),
            (B, spec.action_dim),
            device=dev,
        )
        self.reward_spec = Unbounded((B, 1), device=dev)
        self.done_spec = Composite(
            {
                k: Categorical(2, (B, 1), dtype=torch.bool, device=dev)
                for k in (keys.DONE, keys.TERMINATED, keys.TRUNCATED)
            },
            shape=(B,),
            device=dev,
        )

    # -- conversion ----------------------------------------------------------------
    def _obs_to_td(self, obs: dict, info: dict) -> TensorDict:
        dev = self.device
        agent, extra = obs["agent"], obs["extra"]
        success = info["success"].to(dev).reshape(self.num_envs, 1).bool()
        self._success_once |= success
        out = {
            keys.PROPRIO: torch.cat([agent["qpos"], agent["qvel"]], dim=-1).to(dev),
            keys.TCP_POSE: extra["motif_tcp_pose"].to(dev),
            keys.TASK_STATE: extra["motif_task_state"].to(dev),
            keys.TASK_STATE_MASK: self._entity_mask,
            keys.ROBOT_ID: self._robot_id,
            keys.TASK_ID: self._task_id,
            keys.INSTRUCTION_ID: self._instruction_id,
            keys.EPISODE_SEED: self._episode_seed,
            keys.SUCCESS: success,
            keys.SUCCESS_ONCE: self._success_once.clone(),
        }
        if self.use_rgb:
            for uid, key in _CAMERA_KEYS.items():
                if uid in obs.get("sensor_data", {}):
                    out[key] = obs["sensor_data"][uid]["rgb"].to(dev)
        return TensorDict(out, batch_size=self.batch_size, device=dev)

    # -- EnvBase API ---------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = tensordict.get("_reset", None) if tensordict is not None else None
        options = {}
        if mask is not None and not bool(mask.all()):
            env_idx = mask.reshape(self.num_envs).nonzero().squeeze(-1)
            options["env_idx"] = env_idx.to(self._sim_device)
            self._success_once[env_idx] = False
        else:
            self._success_once.zero_()
        obs, info = self._env.reset(
            seed=self._next_reset_seed(options.get("env_idx")), options=options
        )
        seeds = torch.as_tensor(self._env.unwrapped._episode_seed, dtype=torch.int64).reshape(-1)
        self._episode_seed = seeds.to(self.device).expand(self.num_envs).clone()
        td = self._obs_to_td(obs, info)
        false = torch.zeros(self.num_envs, 1, dtype=torch.bool, device=self.device)
        td.update({keys.DONE: false, keys.TERMINATED: false.clone(), keys.TRUNCATED: false.clone()})
        return td

    def _next_reset_seed(self, env_idx: torch.Tensor | None):
        """Seed(s) for this reset: ``set_seed``'s, else the next scheduled ones, else None."""
        n = self.num_envs if env_idx is None else len(env_idx)
        if self._pending_seed is not None:
            seed, self._pending_seed = self._pending_seed, None
            return seed if self.num_envs == 1 else [seed + i for i in range(n)]
        if self._episode_seeds:
            seeds, self._episode_seeds = self._episode_seeds[:n], self._episode_seeds[n:]
            if len(seeds) == n:
                return seeds[0] if self.num_envs == 1 else seeds
        return None

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(keys.ACTION).to(self._sim_device)
        obs, reward, terminated, truncated, info = self._env.step(action)
        td = self._obs_to_td(obs, info)
        B = (self.num_envs, 1)
        terminated = torch.as_tensor(terminated, device=self.device).reshape(B).bool()
        truncated = torch.as_tensor(truncated, device=self.device).reshape(B).bool()
        if self.ignore_terminations:
            terminated = torch.zeros_like(terminated)
        td.update(
            {
                keys.REWARD: torch.as_tensor(reward, device=self.device).reshape(B).float(),
                keys.TERMINATED: terminated,
                keys.TRUNCATED: truncated,
                keys.DONE: terminated | truncated,
            }
        )
        return td

    def _set_seed(self, seed: int | None) -> None:
        # ManiSkill seeds its main RNG on a seeded reset, which fixes every later episode.
        self._pending_seed = seed

    def close(self, *, raise_if_closed: bool = True):
        try:
            self._env.close()
        finally:
            super().close(raise_if_closed=raise_if_closed)
