"""Min/max stats of the DP's state observation (TCP pose + task state, masked entity rows):
range, round trip, masked rows left out."""

import torch

from motif_rl.data.normalization import masked_minmax_per_robot, observation_stats


def _obs(N=300, E=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    tcp = torch.randn(N, 7, generator=g) * 0.3 + 0.5
    state = torch.randn(N, E, 7, generator=g) * torch.tensor([1.0, 2.0, 0.5])[:, None]
    mask = torch.ones(N, E, dtype=torch.bool)
    mask[:, 2] = False  # the third entity never exists ...
    mask[::3, 1] = False  # ... the second only on some rows
    state[~mask] = 100.0  # padding rows hold garbage that must not enter the stats
    rid = torch.randint(0, 2, (N,), generator=g)
    return tcp, state, mask, rid


def test_real_rows_map_into_minus_one_one_and_round_trip():
    tcp, state, mask, rid = _obs()
    norm = observation_stats(tcp, state, mask, rid, num_robots=3)
    assert norm.low.shape == (3, 7 + 21)
    flat = torch.cat([tcp, state.reshape(len(tcp), -1)], dim=1)
    y = norm.normalize(flat, rid)
    real = torch.cat([torch.ones(len(tcp), 7, dtype=torch.bool), mask.repeat_interleave(7, 1)], 1)
    assert y[real].min() >= -1 - 1e-5 and y[real].max() <= 1 + 1e-5
    for r in (0, 1):  # each robot's own extremes hit -1 / +1 on a real dim
        assert torch.isclose(y[rid == r][:, 0].min(), torch.tensor(-1.0), atol=1e-5)
        assert torch.isclose(y[rid == r][:, 0].max(), torch.tensor(1.0), atol=1e-5)
    torch.testing.assert_close(norm.denormalize(y, rid), flat, atol=1e-4, rtol=1e-5)
    # the never-present entity and the robot without data keep the identity range
    assert (norm.low[:, 7 + 14 :] == -1).all() and (norm.high[:, 7 + 14 :] == 1).all()
    assert (norm.low[2] == -1).all() and (norm.high[2] == 1).all()
    # garbage in masked rows did not widen the range of the partly-present entity
    assert (norm.high[:2, 7 + 7 : 7 + 14] < 50).all()


def test_masked_minmax_ignores_invalid_entries():
    x = torch.tensor([[1.0, 5.0], [3.0, -7.0], [2.0, 9.0]])
    valid = torch.tensor([[True, True], [True, False], [True, False]])
    low, high = masked_minmax_per_robot(x, valid, torch.zeros(3, dtype=torch.long), 1)
    torch.testing.assert_close(low, torch.tensor([[1.0, 5.0]]))
    torch.testing.assert_close(high, torch.tensor([[3.0, 5.0]]))
