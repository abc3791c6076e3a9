import torch

from motif_rl.residual.spaces import ResidualAction

LOW = torch.tensor([-1.0, -2.0, 0.0])
HIGH = torch.tensor([1.0, 2.0, 0.5])


def test_zero_residual_gives_the_base_action_bit_for_bit():
    act = ResidualAction(LOW, HIGH, torch.full((3,), 0.1))
    base = torch.tensor([[0.3, -1.7, 0.25], [1.5, -3.0, 0.7]])  # second row lies outside the bounds
    out = act.combine(base, torch.zeros(2, 3))
    assert torch.equal(out, base)


def test_residual_moves_at_most_alpha_of_the_half_range_and_stays_in_bounds():
    alpha = torch.tensor([0.1, 0.5, 0.2])
    act = ResidualAction(LOW, HIGH, alpha)
    g = torch.Generator().manual_seed(0)
    base = LOW + (HIGH - LOW) * torch.rand(1000, 3, generator=g)
    residual = 4 * torch.rand(1000, 3, generator=g) - 2  # beyond [-1, 1]: clipped
    out = act.combine(base, residual)
    limit = alpha * (HIGH - LOW) / 2
    assert bool(((out - base).abs() <= limit + 1e-6).all())
    assert bool(
        ((out - base).abs() >= limit - 1e-6).any()
    )  # the bound is reached, not just respected
    assert bool((out >= LOW).all()) and bool((out <= HIGH).all())


def test_normalize_maps_bounds_to_minus_one_and_one():
    act = ResidualAction(LOW, HIGH, torch.full((3,), 0.1))
    assert torch.allclose(act.normalize(LOW), -torch.ones(3)) and torch.allclose(
        act.normalize(HIGH), torch.ones(3)
    )
