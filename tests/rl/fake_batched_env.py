"""A stand-in for ``make_env(robot, task, num_envs=N)`` without a simulator (nor a GPU).

Same keys, specs, batch [N] and partial resets through ``"_reset"`` as ``ManiSkillWrapper``;
toy dynamics instead of physics. Row i's episodes last ``lengths[i]`` steps (then truncated);
with ``success_at[i] = k`` the row succeeds from its k-th step on (terminated there unless
``ignore_terminations``). ``proprio = [qpos (J) | qvel (J)]`` with ``qvel[0]`` = steps into the
episode, ``qvel[1]`` = the row, ``qvel[2]`` = episodes begun in that row, so tests can read
which episode an observation belongs to. It records every executed action and every reset.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from motif_rl import keys
from motif_rl.embodiment import get_embodiment
from motif_rl.envs.spec import MAX_TASK_ENTITIES, load_pair_spec


class FakeBatchedPairEnv(EnvBase):
    def __init__(
        self, lengths, success_at=None, ignore_terminations=True, robot="widowxai", task="PushCube"
    ):
        N = len(lengths)
        super().__init__(batch_size=torch.Size([N]))
        self.embodiment, self.pair_spec = get_embodiment(robot), load_pair_spec(robot, task)
        self.lengths = torch.tensor(lengths).reshape(N, 1)
        self.success_at = torch.tensor(
            [-1 if s is None else s for s in (success_at or [None] * N)]
        ).reshape(N, 1)
        self.ignore_terminations = ignore_terminations
        self.J, self.A = self.embodiment.proprio_dim // 2, self.embodiment.action_dim
        # asymmetric bounds, different in every dim
        low, high = -torch.linspace(1.0, 2.0, self.A), torch.linspace(1.5, 3.0, self.A)
        flag = Categorical(2, (N, 1), dtype=torch.bool)
        self.observation_spec = Composite(
            {
                keys.PROPRIO: Unbounded((N, 2 * self.J)),
                keys.TCP_POSE: Unbounded((N, 7)),
                keys.TASK_STATE: Unbounded((N, MAX_TASK_ENTITIES, 7)),
                keys.SUCCESS: flag.clone(),
                keys.SUCCESS_ONCE: flag.clone(),
            },
            shape=(N,),
        )
        self.action_spec = Bounded(
            low.expand(N, -1).clone(), high.expand(N, -1).clone(), (N, self.A)
        )
        self.reward_spec = Unbounded((N, 1))
        self.done_spec = Composite(
            {k: flag.clone() for k in (keys.DONE, keys.TERMINATED, keys.TRUNCATED)}, shape=(N,)
        )
        self.t = torch.zeros(N, 1, dtype=torch.long)
        self.episodes = torch.zeros(N, 1, dtype=torch.long)
        self.qpos = torch.zeros(N, self.J)
        self.success_once = torch.zeros(N, 1, dtype=torch.bool)
        self.executed: list[torch.Tensor] = []  # (N, A) per step
        self.resets: list[tuple[list[int], int | None]] = []  # (rows reset, seed given)
        self._pending_seed = None

    def _obs(self, success):
        N = self.batch_size[0]
        qvel = torch.zeros(N, self.J)
        qvel[:, 0], qvel[:, 1], qvel[:, 2] = (
            self.t[:, 0].float(),
            torch.arange(N).float(),
            self.episodes[:, 0].float(),
        )
        task_state = self.qpos[:, :1, None].expand(N, MAX_TASK_ENTITIES, 7) * torch.arange(1.0, 8.0)
        return TensorDict(
            {
                keys.PROPRIO: torch.cat([self.qpos, qvel], -1),
                keys.TCP_POSE: self.qpos[:, :7].clone(),
                keys.TASK_STATE: task_state,
                keys.SUCCESS: success,
                keys.SUCCESS_ONCE: self.success_once.clone(),
            },
            batch_size=self.batch_size,
        )

    def _reset(self, tensordict=None, **kwargs):
        N = self.batch_size[0]
        mask = tensordict.get("_reset", None) if tensordict is not None else None
        rows = torch.arange(N) if mask is None else mask.reshape(N).nonzero().squeeze(-1)
        self.resets.append((rows.tolist(), self._pending_seed))
        self._pending_seed = None
        for i in rows.tolist():
            self.episodes[i] += 1
            self.t[i] = 0
            self.success_once[i] = False
            # a start state that depends only on (row, episode): two fakes run the same episodes
            self.qpos[i] = 0.1 * (i + 1) * torch.sin(torch.arange(self.J) + float(self.episodes[i]))
        td = self._obs(torch.zeros(N, 1, dtype=torch.bool))
        false = torch.zeros(N, 1, dtype=torch.bool)
        td.update({keys.DONE: false, keys.TERMINATED: false.clone(), keys.TRUNCATED: false.clone()})
        return td

    def _step(self, tensordict):
        action = tensordict.get(keys.ACTION)
        self.executed.append(action.clone())
        self.qpos[:, : self.A] += 0.5 * (action - self.qpos[:, : self.A])
        self.t += 1
        success = (self.success_at > 0) & (self.t >= self.success_at)
        self.success_once |= success
        terminated = success & (not self.ignore_terminations)
        truncated = self.t >= self.lengths
        td = self._obs(success)
        td.update(
            {
                keys.REWARD: -(self.qpos**2).sum(-1, keepdim=True),
                keys.TERMINATED: terminated,
                keys.TRUNCATED: truncated,
                keys.DONE: terminated | truncated,
            }
        )
        return td

    def _set_seed(self, seed):
        self._pending_seed = seed
