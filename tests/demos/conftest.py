"""A tiny real dataset (Panda PushCube, 2 demos), generated once per test session."""

import shutil

import pytest

from motif_rl.demos.generate import GenerateConfig, generate


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos") / "d"
    errors = generate(
        GenerateConfig(out=out, robots=["panda"], tasks=["PushCube"], num=2, seed=0, command="test")
    )
    assert errors == {}
    return out


@pytest.fixture()
def dataset_copy(tiny_dataset, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(tiny_dataset, dst)
    return dst
