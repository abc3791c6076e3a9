"""Pose windows with the gripper channel (tokenizer.model.gripper_channel): the same draws, the
same 9 pose values, one more value per step from the stored gripper commands."""

import pytest
import torch

from motif_rl import keys
from motif_rl.canonical import gripper_state, gripper_tables
from motif_rl.config import DataConfig
from motif_rl.data.buffer import load_demonstrations
from motif_rl.data.sources import WindowSource
from motif_rl.data.windows import StageIIIWindows, StageIWindows


@pytest.fixture(scope="module")
def ds(syn_dir, tmp_path_factory):
    return load_demonstrations(syn_dir, cache_root=tmp_path_factory.mktemp("cache"), progress=False)


@pytest.mark.parametrize("sampler", [StageIWindows, StageIIIWindows])
def test_channel_adds_one_value_and_keeps_the_pose(ds, sampler):
    off = sampler(ds, batch_size=128, seed=5).sample()
    on = sampler(ds, batch_size=128, seed=5, gripper_channel=True).sample()
    assert torch.equal(on[keys.EPISODE_ID], off[keys.EPISODE_ID])  # the channel draws nothing
    assert off[keys.POSE_WINDOW].shape == (128, 32, 9) and on[keys.POSE_WINDOW].shape[-1] == 10
    assert torch.equal(on[keys.POSE_WINDOW][..., :9], off[keys.POSE_WINDOW])
    grip = on[keys.POSE_WINDOW][..., 9]
    # synthetic demos command fully open, then fully closed after the grasp: both ends occur
    assert set(grip.unique().tolist()) == {-1.0, 1.0}


def test_channel_is_each_rows_commanded_gripper(ds):
    b = StageIWindows(ds, batch_size=64, seed=6, gripper_channel=True).sample()
    index, values = gripper_tables()
    for i in range(64):
        rec = ds.episodes[int(b[keys.EPISODE_ID][i])]
        prog = ds.data[keys.PROGRESS][rec.start : rec.start + rec.length]
        t = int(torch.isclose(prog, b[keys.PROGRESS][i]).nonzero()[0])
        real = min(32, rec.length - t)
        rows = torch.arange(32).clamp_max(real - 1) + rec.start + t  # padding repeats the last row
        rid = int(b[keys.ROBOT_ID][i])
        command = ds.data[keys.ACTION][rows, int(index[rid])]
        expect = gripper_state(command, values[rid, 0], values[rid, 1])
        assert torch.equal(b[keys.POSE_WINDOW][i, :, 9], expect)


def test_window_source_passes_the_switch(ds):
    data = DataConfig(allocation={"panda": {"PushCube": "full"}}, window_size=32)
    gen = torch.Generator().manual_seed(0)
    for stage in ("tokenizer", "predictor", "policy"):
        src = WindowSource(ds, data, stage, gripper_channel=True)
        assert src.sample(8, gen)[keys.POSE_WINDOW].shape == (8, 32, 10), stage
    assert WindowSource(ds, data, "tokenizer").sample(8, gen)[keys.POSE_WINDOW].shape[-1] == 9
