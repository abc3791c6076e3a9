"""Per-embodiment min/max normalisation: range, round trips, serialisation."""

import torch
from safetensors.torch import load_file, save_file

from motif_rl import keys
from motif_rl.data.buffer import load_demonstrations
from motif_rl.data.normalization import EmbodimentNormalizer, NormalizationStats, compute_stats


def test_round_trip_and_range():
    g = torch.Generator().manual_seed(0)
    x = (
        torch.randn(200, 5, generator=g) * torch.tensor([1.0, 10.0, 0.1, 0.0, 3.0]) + 2.0
    )  # dim 3 constant
    rid = torch.randint(0, 2, (200,), generator=g)
    stats = compute_stats(x, x[:, :3], rid, ["a", "b", "c"])
    norm = stats.proprio_normalizer()
    y = norm.normalize(x, rid)
    assert y.min() >= -1 - 1e-6 and y.max() <= 1 + 1e-6
    assert torch.allclose(y[:, 3], torch.zeros(200))  # constant dims map to 0 ...
    assert torch.allclose(norm.denormalize(y, rid), x, atol=1e-5)  # ... and still round-trip
    for r in (0, 1):  # per robot: each robot's own min/max hits -1/+1
        assert torch.allclose(y[rid == r][:, 0].min(), torch.tensor(-1.0)) and torch.allclose(
            y[rid == r][:, 0].max(), torch.tensor(1.0)
        )
    # a robot without data keeps the identity
    ident = EmbodimentNormalizer(stats.proprio_low, stats.proprio_high)
    two = torch.full((4,), 2, dtype=torch.long)
    assert torch.allclose(ident.normalize(x[:4], two), x[:4])


def test_chunk_shaped_inputs():
    stats = compute_stats(
        torch.randn(50, 4), torch.rand(50, 3) * 4 - 1, torch.zeros(50, dtype=torch.long), ["a"]
    )
    n = stats.action_normalizer()
    chunk = torch.rand(6, 16, 3) * 4 - 1
    rid = torch.zeros(6, dtype=torch.long)
    assert torch.allclose(n.denormalize(n.normalize(chunk, rid), rid), chunk, atol=1e-5)


def test_serialisation_round_trips(tmp_path, syn_dir):
    ds = load_demonstrations(syn_dir, cache_root=tmp_path / "c", progress=False)
    stats = ds.stats
    back = NormalizationStats.from_json(stats.to_json())
    save_file(stats.state_dict(), tmp_path / "n.safetensors")
    loaded = NormalizationStats.from_state_dict(stats.robots, load_file(tmp_path / "n.safetensors"))
    for other in (back, loaded):
        for k in ("proprio_low", "proprio_high", "action_low", "action_high"):
            assert torch.equal(getattr(other, k), getattr(stats, k))
    # the stats are this dataset's per-robot ranges
    rid = ds.data[keys.ROBOT_ID]
    a = ds.data[keys.ACTION]
    assert torch.equal(stats.action_low[0], a[rid == 0].min(0).values)
    module = stats.action_normalizer()
    assert set(module.state_dict()) == {"low", "high"}
