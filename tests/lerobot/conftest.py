"""Tiny synthetic datasets and their LeRobot exports (seconds to write), and a guard that removes
data-only robots a test registers (the registry is per process)."""

import h5py
import numpy as np
import pytest

from motif_rl.data.synthetic import write_synthetic_dataset


@pytest.fixture(scope="session")
def syn_dir(tmp_path_factory):
    """panda + xarm6 x PushCube + PullCube x 2 episodes of 8..12 steps."""
    return write_synthetic_dataset(
        tmp_path_factory.mktemp("syn"),
        robots=["panda", "xarm6"],
        tasks=["PushCube", "PullCube"],
        episodes_per_pair=2,
        min_steps=8,
        max_steps=12,
    )


@pytest.fixture(scope="session")
def rgb_dir(tmp_path_factory):
    """panda/PushCube with smooth 16x16 base-camera images (a moving gradient: what h264 keeps)."""
    root = write_synthetic_dataset(
        tmp_path_factory.mktemp("rgb"),
        robots=["panda"],
        tasks=["PushCube"],
        episodes_per_pair=2,
        min_steps=8,
        max_steps=12,
        rgb=True,
    )
    with h5py.File(root / "panda" / "PushCube.h5", "r+") as f:
        for name in f:
            ds = f[f"{name}/obs/sensor_data/base_camera/rgb"]
            n = ds.shape[0]
            y, x = np.mgrid[0:16, 0:16]
            frames = np.stack(
                [np.stack([x * 12 + t * 4, y * 12, np.full_like(x, 128)], -1) for t in range(n)]
            )
            ds[...] = np.clip(frames, 0, 255).astype(np.uint8)
    return root


@pytest.fixture(scope="session")
def exported(syn_dir, tmp_path_factory):
    from motif_rl.lerobot.export import export_lerobot

    out = tmp_path_factory.mktemp("lerobot")
    export_lerobot(syn_dir, out)
    return out


@pytest.fixture()
def forget_robots():
    """Names appended here are removed from the robot registry after the test."""
    from motif_rl.embodiment.registry import _REGISTRY

    names: list[str] = []
    yield names
    for name in names:
        _REGISTRY.pop(name, None)
