"""A small generated window source for the loop tests (the real ones come from motif_rl.data).

Robot r, task t: a smooth task-specific curve, scaled and offset per robot, sampled as
episodes of varying length; windows of H steps start anywhere, padded past the end.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict

from motif_rl import keys


class ToyWindowSource:
    def __init__(
        self,
        robots: int = 3,
        tasks: int = 2,
        episodes: int = 4,
        window: int = 32,
        seed: int = 0,
        nan_at_call: int | None = None,
    ):
        g = torch.Generator().manual_seed(seed)
        self.window = window
        self.episodes = []  # (robot, task, poses (T, 9))
        for r in range(robots):
            for t in range(tasks):
                for _ in range(episodes):
                    T = int(torch.randint(40, 70, (1,), generator=g))
                    s = torch.linspace(0, 1, T)
                    pos = torch.stack(
                        [
                            torch.sin((t + 1) * math.pi * s),
                            torch.cos((t + 1) * s),
                            s * (1 + 0.3 * r),
                        ],
                        -1,
                    ) * (0.5 + 0.2 * r)
                    pos = pos + 0.01 * torch.randn(T, 3, generator=g)
                    ang = 0.5 * s * (t + 1)
                    rot6d = torch.stack(
                        [
                            torch.cos(ang),
                            torch.sin(ang),
                            0 * s,
                            -torch.sin(ang),
                            torch.cos(ang),
                            0 * s,
                        ],
                        -1,
                    )
                    self.episodes.append((r, t, torch.cat([pos, rot6d], -1)))
        self.num_windows = sum(p.shape[0] for _, _, p in self.episodes)
        self.calls = 0
        self.nan_at_call = nan_at_call

    def sample(self, batch_size: int, generator: torch.Generator) -> TensorDict:
        H = self.window
        idx = torch.randint(len(self.episodes), (batch_size,), generator=generator)
        u = torch.rand(batch_size, generator=generator)
        pose, prog, mask, rid, tid = [], [], [], [], []
        for i, frac in zip(idx.tolist(), u.tolist()):
            r, t, p = self.episodes[i]
            T = p.shape[0]
            start = int(frac * (T - 1))
            steps = torch.arange(start, start + H)
            valid = steps < T
            steps = steps.clamp(max=T - 1)
            w = p[steps].clone()
            w[:, :3] -= w[0, :3].clone()
            pose.append(w)
            prog.append(steps.float() / (T - 1))
            mask.append(valid)
            rid.append(r)
            tid.append(t)
        self.calls += 1
        x = torch.stack(pose)
        if self.nan_at_call is not None and self.calls == self.nan_at_call:
            x[0, 0, 0] = float("nan")
        tids = torch.tensor(tid)
        return TensorDict(
            {
                keys.POSE_WINDOW: x,
                keys.WINDOW_PROGRESS: torch.stack(prog),
                keys.WINDOW_MASK: torch.stack(mask),
                keys.ROBOT_ID: torch.tensor(rid),
                keys.TASK_ID: tids,
                keys.INSTRUCTION_ID: tids,
            },
            batch_size=[batch_size],
        )
