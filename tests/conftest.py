"""Shared test set-up: one torch thread (CI has 2 cores) and quiet ManiSkill warnings."""

import logging
import warnings

import pytest
import torch

torch.set_num_threads(1)
logging.getLogger("mani_skill").setLevel(logging.ERROR)
warnings.filterwarnings("ignore", module="gymnasium")


@pytest.fixture(autouse=True)
def _robot_registry_isolated():
    """Robots a test registers (plugins, data-only robots) do not leak into later tests: the
    checkpoints those write would carry them in their robot table."""
    from motif_rl.embodiment import registry

    saved = dict(registry._REGISTRY)
    yield
    registry._REGISTRY.clear()
    registry._REGISTRY.update(saved)
