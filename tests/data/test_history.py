"""Observation-history windows of the DP baseline: the rows they read, the padding at the
episode start, the chunk from t - To + 1, the same draws as Stage III, train-split stats."""

import pytest
import torch

from motif_rl import keys
from motif_rl.config import DataConfig
from motif_rl.data.buffer import load_demonstrations
from motif_rl.data.history import HISTORY, HistorySource, history_rows
from motif_rl.data.sources import WindowSource
from motif_rl.data.split import SplitSpec

ALLOCATION = {r: {"PushCube": "full", "PickCube": "few"} for r in ("panda", "xarm6", "widowxai")}


def test_history_rows_clamp_at_the_episode_start():
    ep = torch.tensor([0, 0, 0, 1, 1, 1, 1])
    t = torch.tensor([0, 2, 3, 4, 6])
    assert history_rows(t, ep, 3).tolist() == [
        [0, 0, 0],
        [0, 1, 2],
        [3, 3, 3],
        [3, 3, 4],
        [4, 5, 6],
    ]


@pytest.fixture(scope="module")
def split(syn_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("hist")
    spec = SplitSpec(allocation=ALLOCATION, shots=1, full_demos=2, val_fraction=0.5)
    train = load_demonstrations(syn_dir, spec, cache_root=root, progress=False)
    val = load_demonstrations(syn_dir, spec, subset="val", cache_root=root, progress=False)
    return train, val, DataConfig(allocation=ALLOCATION, window_size=32, action_horizon=16)


def test_windows_carry_the_history_and_the_shifted_chunk(split):
    train, _, data = split
    stage3 = WindowSource(train, data, "policy")
    src = HistorySource.from_window_source(stage3, obs_horizon=2, pred_horizon=16)
    a = src.sample(64, torch.Generator().manual_seed(3))
    b = stage3.sample(64, torch.Generator().manual_seed(3))
    for k in (keys.ACTION_CHUNK, keys.PROPRIO, keys.TCP_POSE, keys.EPISODE_ID):
        torch.testing.assert_close(a[k], b[k])  # the very same Stage III windows
    h = a[HISTORY]
    assert h[keys.PROPRIO].shape == (64, 2, train.max_proprio_dim)
    assert h[keys.TASK_STATE].shape == (64, 2, 3, 7) and h[keys.ACTION_CHUNK].shape[1] == 16
    # newest history step = the window's observation; chunk[1:] = the Stage III chunk's first 15
    torch.testing.assert_close(h[keys.PROPRIO][:, 1], a[keys.PROPRIO])
    torch.testing.assert_close(h[keys.TCP_POSE][:, 1], a[keys.TCP_POSE])
    torch.testing.assert_close(h[keys.ACTION_CHUNK][:, 1:], a[keys.ACTION_CHUNK][:, :15])
    # at an episode's first row the older step repeats it (observation and action)
    first = a[keys.PROGRESS] == 0
    assert first.any() and (~first).any()
    torch.testing.assert_close(h[keys.TCP_POSE][first, 0], h[keys.TCP_POSE][first, 1])
    torch.testing.assert_close(h[keys.ACTION_CHUNK][first, 0], h[keys.ACTION_CHUNK][first, 1])
    # elsewhere the older step is the storage row before t: its observation and action
    t = src._samplers[64]._last_idx[:, 0]
    prev, rid = (t - 1)[~first], a[keys.ROBOT_ID][~first]
    p_norm, a_norm = train.stats.proprio_normalizer(), train.stats.action_normalizer()
    p_mask, a_mask = a[keys.PROPRIO_DIM_MASK][~first], a[keys.ACTION_DIM_MASK][~first]
    col = train.data
    torch.testing.assert_close(
        h[keys.PROPRIO][~first, 0], p_norm.normalize(col[keys.PROPRIO][prev], rid) * p_mask
    )
    torch.testing.assert_close(
        h[keys.ACTION_CHUNK][~first, 0], a_norm.normalize(col[keys.ACTION][prev], rid) * a_mask
    )


def test_validation_windows_use_the_training_stats(split):
    train, val, data = split
    plain = HistorySource(val, data, 2, 16)
    with_train = HistorySource(val, data, 2, 16, stats=train.stats)
    a = plain.sample(32, torch.Generator().manual_seed(0))
    b = with_train.sample(32, torch.Generator().manual_seed(0))
    rid = a[keys.ROBOT_ID]
    raw = val.stats.action_normalizer().denormalize(a[keys.ACTION_CHUNK], rid)
    expect = train.stats.action_normalizer().normalize(raw, rid) * a[keys.ACTION_DIM_MASK][:, None]
    torch.testing.assert_close(b[keys.ACTION_CHUNK], expect, atol=1e-5, rtol=1e-5)


def test_a_prediction_horizon_the_windows_cannot_fill_is_refused(split):
    train, _, data = split
    with pytest.raises(ValueError, match="data.action_horizon >= 19"):
        HistorySource(train, data, 2, 20).sample(4, torch.Generator().manual_seed(0))
