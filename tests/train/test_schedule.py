import math

import pytest
import torch

from motif_rl.train.schedule import WarmupCosine, warmup_cosine_scheduler


def test_warmup_then_cosine():
    f = WarmupCosine(total_steps=100, warmup_ratio=0.05)
    assert f.warmup_steps == 5
    assert [f(s) for s in range(5)] == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0])
    assert f(5) == pytest.approx(1.0)
    assert f(5 + 95 // 2) == pytest.approx(0.5 * (1 + math.cos(math.pi * 47 / 95)))
    assert f(100) == pytest.approx(0.0)


def test_scheduler_drives_the_optimizer_lr():
    opt = torch.optim.AdamW([torch.nn.Parameter(torch.zeros(1))], lr=1e-3)
    sched = warmup_cosine_scheduler(opt, total_steps=10, warmup_ratio=0.2)
    lrs = []
    for _ in range(10):
        lrs.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert lrs[0] == pytest.approx(5e-4) and lrs[1] == pytest.approx(1e-3)
    assert lrs[-1] < lrs[2]
