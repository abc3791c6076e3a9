"""EMA of a network's weights (the DP baseline's, Stage III's): the decay rule of
diffusion_policy's EMAModel and the update math."""

import torch
from torch import nn

from motif_rl.nn.ema import EMA


def test_decay_follows_the_warmup_rule_and_its_cap():
    ema = EMA(nn.Linear(2, 2), power=0.75, max_decay=0.9999)
    assert ema.decay(0) == 0.0 and ema.decay(1) == 0.0  # the first two updates copy
    assert abs(ema.decay(2) - (1 - 2**-0.75)) < 1e-12
    assert abs(ema.decay(10_001) - (1 - 10_001**-0.75)) < 1e-12  # ~0.999 after 10k updates
    assert ema.decay(10**9) == 0.9999


def test_update_is_the_exponential_average_and_counts_updates():
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(3, 4), nn.BatchNorm1d(4))
    ema = EMA(net, power=0.75)
    history, expected = [], None
    for n in range(5):
        with torch.no_grad():
            for p in net.parameters():
                p.add_(torch.randn_like(p))
            net[1].running_mean.add_(1.0)
        theta = [p.detach().clone() for p in net.parameters()]
        history.append(theta)
        d = ema.decay(n)
        expected = (
            theta if expected is None else [d * e + (1 - d) * t for e, t in zip(expected, theta)]
        )
        ema.update(net)
    for avg, exp in zip(ema.averaged.parameters(), expected):
        torch.testing.assert_close(avg, exp)
    assert int(ema.num_updates) == 5
    # buffers are copied, not averaged; the average is frozen and in eval mode
    torch.testing.assert_close(ema.averaged[1].running_mean, net[1].running_mean)
    assert not any(p.requires_grad for p in ema.averaged.parameters())
    ema.train()
    assert not ema.averaged.training
    # later updates move the average only part of the way
    assert (ema.averaged[0].weight - history[-1][0]).abs().max() > 0


def test_state_dict_round_trip_continues_the_same_average():
    net = nn.Linear(2, 2)
    a = EMA(net)
    for _ in range(3):
        a.update(net)
    b = EMA(nn.Linear(2, 2))
    b.load_state_dict(a.state_dict())
    assert int(b.num_updates) == 3
    torch.testing.assert_close(b.averaged.weight, a.averaged.weight)
