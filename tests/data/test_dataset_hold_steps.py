"""Training refuses a dataset whose manifest records another hold_steps than data.hold_steps."""

import dataclasses
import json

import pytest

from motif_rl.config import DataConfig
from motif_rl.data.sources import dataset_folder


def _config(folder, hold_steps):
    return dataclasses.replace(
        DataConfig(), source="demos", dataset_dir=str(folder), hold_steps=hold_steps
    )


def test_hold_steps_must_match_the_manifest(tmp_path):
    (tmp_path / "manifest.json").write_text(json.dumps({"hold_steps": 20}))
    assert dataset_folder(_config(tmp_path, 20)) == tmp_path
    with pytest.raises(
        RuntimeError, match=r"--hold-steps 20.*data.hold_steps=0.*set data.hold_steps=20"
    ):
        dataset_folder(_config(tmp_path, 0))


def test_a_manifest_without_the_field_counts_as_zero(tmp_path):
    (tmp_path / "manifest.json").write_text(json.dumps({"robots": ["panda"]}))
    assert dataset_folder(_config(tmp_path, 0)) == tmp_path
    with pytest.raises(RuntimeError, match=r"--hold-steps 0"):
        dataset_folder(_config(tmp_path, 5))


def test_no_manifest_is_not_checked(tmp_path):
    assert dataset_folder(_config(tmp_path, 5)) == tmp_path
