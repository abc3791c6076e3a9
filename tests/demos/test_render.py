"""RGB replay of a state-only dataset adds camera frames and keeps everything else."""

import h5py
import numpy as np
import pytest

from motif_rl.data.trajectory_check import validate_pair
from motif_rl.data.trajectory_file import pair_paths, read_json
from motif_rl.demos.render import RenderError, render_dataset, render_pairs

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


@pytest.fixture(scope="module")
def two_pairs(tiny_dataset, tmp_path_factory):
    """tiny_dataset plus a 1-demo panda/PullCube pair."""
    import shutil

    from motif_rl.demos.generate import GenerateConfig, generate

    out = tmp_path_factory.mktemp("two") / "d"
    shutil.copytree(tiny_dataset, out)
    cfg = GenerateConfig(
        out=out, robots=["panda"], tasks=["PullCube"], num=1, seed=0, command="test"
    )
    assert generate(cfg) == {}
    return out


def _images(root, robot, task) -> dict:
    with h5py.File(pair_paths(root, robot, task)[0]) as f:
        return {
            f"{traj}/{cam}": f[f"{traj}/obs/sensor_data/{cam}/rgb"][()]
            for traj in f
            for cam in f[f"{traj}/obs/sensor_data"]
        }


def test_render_pairs_in_two_processes_matches_one(two_pairs, tmp_path):
    jobs = [("panda", "PushCube", 1), ("panda", "PullCube", 1)]
    one = render_pairs(two_pairs, tmp_path / "one", jobs, workers=1)
    two = render_pairs(two_pairs, tmp_path / "two", jobs, workers=2)
    assert one == two == {("panda", "PushCube"): 1, ("panda", "PullCube"): 1}
    for _, task, _ in jobs:
        a, b = _images(tmp_path / "one", "panda", task), _images(tmp_path / "two", "panda", task)
        assert a and sorted(a) == sorted(b)
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{task} {key}")
        validate_pair(tmp_path / "two", "panda", task)


@pytest.mark.parametrize("workers", [1, 2])
def test_render_pairs_names_a_pair_that_fails(tiny_dataset, tmp_path, workers):
    dst = tmp_path / "rgb"
    jobs = [("panda", "PickCube", 1), ("panda", "PushCube", 1)]  # PickCube: not in the source
    with pytest.raises(RenderError, match="panda/PickCube") as info:
        render_pairs(tiny_dataset, dst, jobs, workers=workers)
    assert "panda/PushCube" not in str(info.value)
    assert not pair_paths(dst, "panda", "PickCube")[0].exists()
    assert not [p for p in dst.rglob("*") if ".tmp" in p.name]  # no half-written file
    if workers == 1:  # in order: it stops at the failing pair
        assert not pair_paths(dst, "panda", "PushCube")[1].exists()
    else:  # the pair already rendering in the other process finishes, whole
        assert validate_pair(dst, "panda", "PushCube").episodes == 1


def test_render_pairs_refuses_a_pair_listed_twice_and_zero_workers(tiny_dataset, tmp_path):
    with pytest.raises(ValueError, match="twice"):
        render_pairs(tiny_dataset, tmp_path, [("panda", "PushCube", 1)] * 2, workers=2)
    with pytest.raises(ValueError, match="--workers"):
        render_pairs(tiny_dataset, tmp_path, [("panda", "PushCube", 1)], workers=0)


def test_render_cli_refuses_zero_workers(tmp_path, capsys):
    from motif_rl.cli import main

    rc = main(
        ["demos", "render", str(tmp_path / "src"), "--out", str(tmp_path / "rgb"), "--workers", "0"]
    )
    assert rc == 1 and "--workers must be >= 1" in capsys.readouterr().err
    assert not (tmp_path / "rgb").exists()  # refused before anything is written
