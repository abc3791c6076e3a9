"""Local pretrained folders (``vision_weights`` / ``language_weights``): a missing or partial one
fails before transformers is asked, naming the folder, what it lacks and how to get it."""

import json
import shutil

import pytest

from motif_rl.encoders.frozen import WeightsFolderError, folder_problems
from motif_rl.encoders.language import load_t5
from motif_rl.encoders.vision import Dinov2ImageEncoder

FIX = "(?s)\n    hf download facebook/dinov2-base --local-dir .*vision_weights="


def _folder(tmp_path, *files, model_type="dinov2"):
    folder = tmp_path / "dinov2-base"
    folder.mkdir()
    for name in files:
        if name == "config.json":
            (folder / name).write_text(json.dumps({"model_type": model_type}))
        else:
            (folder / name).write_bytes(b"x")
    return folder


def _error(folder) -> str:
    with pytest.raises(WeightsFolderError) as info:
        Dinov2ImageEncoder.from_pretrained(str(folder))
    assert isinstance(info.value, FileNotFoundError)  # what the CLIs already catch
    return str(info.value)


def test_missing_folder_names_it_and_the_fix(tmp_path):
    msg = _error(tmp_path / "nowhere")
    assert f"{tmp_path / 'nowhere'} does not exist" in msg
    assert "docs/vision.md" in msg and "vision=cnn" in msg
    with pytest.raises(WeightsFolderError, match=FIX):
        Dinov2ImageEncoder.from_pretrained(str(tmp_path / "nowhere"))


def test_config_without_weights(tmp_path):
    folder = _folder(tmp_path, "config.json")
    msg = _error(folder)
    assert f"{folder} is incomplete" in msg
    assert "lacks the weights (model.safetensors or pytorch_model.bin)" in msg
    assert "it holds: config.json" in msg and "\n    hf download facebook/dinov2-base" in msg


def test_weights_without_config(tmp_path):
    folder = _folder(tmp_path, "model.safetensors")
    msg = _error(folder)
    assert "lacks config.json (it holds: model.safetensors)" in msg
    assert "the weights (" not in msg


def test_empty_folder_and_zero_byte_weights(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "it holds: nothing" in _error(empty)
    folder = _folder(tmp_path, "config.json")
    (folder / "model.safetensors").write_bytes(b"")
    assert "model.safetensors is 0 bytes" in _error(folder)


def test_sharded_weights_with_a_shard_missing(tmp_path):
    folder = _folder(tmp_path, "config.json", "model-00001-of-00002.safetensors")
    index = {"weight_map": {"a": "model-00001-of-00002.safetensors"}}
    index["weight_map"]["b"] = "model-00002-of-00002.safetensors"
    (folder / "model.safetensors.index.json").write_text(json.dumps(index))
    msg = _error(folder)
    assert "1 of the 2 weight shards model.safetensors.index.json names" in msg
    assert "model-00002-of-00002.safetensors" in msg
    (folder / "model-00002-of-00002.safetensors").write_bytes(b"x")
    assert folder_problems(folder, "dinov2") == []


def test_another_models_folder(tmp_path):
    folder = _folder(tmp_path, "config.json", "model.safetensors", model_type="t5")
    assert "it describes a 't5' model" in _error(folder)


def test_hub_cache_folder_points_at_its_snapshot(tmp_path):
    folder = tmp_path / "models--facebook--dinov2-base"
    (folder / "snapshots" / "abc123").mkdir(parents=True)
    msg = _error(folder)
    assert f"point predictor.encoders.vision_weights at {folder / 'snapshots' / 'abc123'}" in msg


def test_truncated_weights_say_the_copy_is_partial(dinov2_dir, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(dinov2_dir, folder)
    weights = folder / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:100])
    msg = _error(folder)
    assert f"weights at {str(folder)!r} cannot be read" in msg
    assert "partial or corrupted copy" in msg and "\n    hf download facebook/dinov2-base" in msg


def test_complete_tiny_folder_still_loads(dinov2_dir):
    assert folder_problems(dinov2_dir, "dinov2") == []
    assert Dinov2ImageEncoder.from_pretrained(str(dinov2_dir), 28).out_dim == 16


def test_t5_folder_without_tokenizer(t5_dir, tmp_path):
    folder = tmp_path / "t5-base"
    folder.mkdir()
    for name in ("config.json", "model.safetensors"):
        shutil.copy(t5_dir / name, folder / name)
    with pytest.raises(
        WeightsFolderError,
        match=r"(?s)t5-base is incomplete: it lacks the tokenizer.*"
        r"hf download google-t5/t5-base.*language_weights=",
    ):
        load_t5(str(folder))
    assert folder_problems(t5_dir, "t5", tokenizer=True) == []
