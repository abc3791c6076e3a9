"""Shared synthetic datasets for the data tests (small: a few seconds to write)."""

import pytest
import torch

from motif_rl.data.synthetic import write_synthetic_dataset

TASKS = ["PushCube", "PickCube"]


@pytest.fixture(scope="session", autouse=True)
def _one_thread():
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def syn_dir(tmp_path_factory):
    """3 robots x 2 tasks x 6 episodes of 10..40 steps."""
    return write_synthetic_dataset(
        tmp_path_factory.mktemp("syn"),
        tasks=TASKS,
        episodes_per_pair=6,
        min_steps=10,
        max_steps=40,
        seed=0,
    )


@pytest.fixture()
def cache_root(tmp_path):
    return tmp_path / "cache"
