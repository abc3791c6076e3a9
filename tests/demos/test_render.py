"""RGB replay of a state-only dataset adds camera frames and keeps everything else."""

import h5py
import numpy as np
import pytest

from motif_rl.data.trajectory_check import validate_pair
from motif_rl.data.trajectory_file import pair_paths, read_json
from motif_rl.demos.render import render_dataset

pytestmark = pytest.mark.sim


def test_render_adds_rgb_frames(tiny_dataset, tmp_path):
    out = tmp_path / "rgb"
    render_dataset(tiny_dataset, out, max_episodes=1)
    summary = validate_pair(out, "panda", "PushCube")
    assert summary.episodes == 1
    h5, js = pair_paths(out, "panda", "PushCube")
    assert read_json(js)["motif"]["obs"] == "rgb"
    with h5py.File(h5) as f, h5py.File(pair_paths(tiny_dataset, "panda", "PushCube")[0]) as src:
        g = f["traj_0"]
        T = g["actions"].shape[0]
        cams = list(g["obs/sensor_data"])
        assert cams
        rgb = g[f"obs/sensor_data/{cams[0]}/rgb"]
        assert rgb.shape[0] == T + 1 and rgb.shape[-1] == 3 and rgb.dtype == np.uint8
        assert rgb[()].std() > 0  # real images, not blank frames
        np.testing.assert_array_equal(g["progress"][()], src["traj_0/progress"][()])


def test_render_refuses_to_overwrite_its_source(tiny_dataset):
    with pytest.raises(FileExistsError):
        render_dataset(tiny_dataset, tiny_dataset)
