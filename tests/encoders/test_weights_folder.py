"""Local pretrained folders (``vision_weights`` / ``language_weights``): a missing or partial one
fails before transformers is asked, naming the folder, what it lacks and how to get it."""

import json
import shutil

import pytest
import torch

from motif_rl.encoders.factory import check_encoder_weights
from motif_rl.encoders.frozen import WeightsFolderError, folder_problems
from motif_rl.encoders.language import load_t5
from motif_rl.encoders.vision import Dinov2ImageEncoder, check_dinov2_weights

FIX = "(?s)\n    hf download facebook/dinov2-base --local-dir .*vision_weights="


def _safetensors(path):
    """A small valid safetensors file (the folder checks read its header, never its tensors)."""
    from safetensors.torch import save_file

    save_file({"w": torch.zeros(3)}, path)


def _folder(tmp_path, *files, model_type="dinov2"):
    folder = tmp_path / "dinov2-base"
    folder.mkdir()
    for name in files:
        if name == "config.json":
            (folder / name).write_text(json.dumps({"model_type": model_type}))
        elif name.endswith(".safetensors"):
            _safetensors(folder / name)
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
    assert "lacks the weights (model.safetensors)" in msg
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
    shard = folder / "model-00002-of-00002.safetensors"
    _safetensors(shard)
    assert folder_problems(folder, "dinov2") == []
    size = shard.stat().st_size
    with shard.open("r+b") as f:
        f.truncate(size - 4)
    assert folder_problems(folder, "dinov2") == [
        f"complete weight shards ({shard.name} is {size - 4} bytes, its header announces {size}: "
        "an interrupted copy?)"
    ]


def test_another_models_folder(tmp_path):
    folder = _folder(tmp_path, "config.json", "model.safetensors", model_type="t5")
    assert "it describes a 't5' model" in _error(folder)


def test_hub_cache_folder_points_at_its_snapshot(tmp_path):
    folder = tmp_path / "models--facebook--dinov2-base"
    (folder / "snapshots" / "abc123").mkdir(parents=True)
    msg = _error(folder)
    assert f"point predictor.encoders.vision_weights at {folder / 'snapshots' / 'abc123'}" in msg


def test_truncated_weights_say_the_copy_is_partial(dinov2_dir, tmp_path):
    """Found from the safetensors header alone, before transformers (and in the pre-flight)."""
    folder = tmp_path / "copy"
    shutil.copytree(dinov2_dir, folder)
    weights = folder / "model.safetensors"
    full = weights.read_bytes()
    weights.write_bytes(full[:-1000])  # the tensor data cut short
    msg = _error(folder)
    assert (
        f"{folder} is incomplete: it lacks complete weights (model.safetensors is "
        f"{len(full) - 1000} bytes, its header announces {len(full)}: an interrupted copy?)" in msg
    )
    assert "\n    hf download facebook/dinov2-base" in msg
    weights.write_bytes(full[:100])  # cut inside the header
    assert "model.safetensors (100 bytes) has no readable safetensors header" in _error(folder)


def test_weights_transformers_cannot_read_say_the_copy_is_corrupted(dinov2_dir, tmp_path):
    """A header of the right size that is not a safetensors header (the pre-flight passes)."""
    folder = tmp_path / "copy"
    shutil.copytree(dinov2_dir, folder)
    weights = folder / "model.safetensors"
    data = bytearray(weights.read_bytes())
    n = int.from_bytes(data[:8], "little")
    header = json.loads(data[8 : 8 + n])
    name = next(k for k in header if k != "__metadata__")
    header[name]["dtype"] = "NOPE"
    text = json.dumps(header, separators=(",", ":")).encode()
    assert len(text) <= n
    weights.write_bytes(bytes(data[:8]) + text.ljust(n) + bytes(data[8 + n :]))
    assert folder_problems(folder, "dinov2") == []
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


def test_a_config_error_too_so_every_cli_prints_it(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):  # run / eval / analyze catch these
        Dinov2ImageEncoder.from_pretrained(str(tmp_path / "nowhere"))


def test_pickled_weights_only_are_refused_with_the_conversion(dinov2_dir, tmp_path):
    from safetensors.torch import load_file

    folder = tmp_path / "dinov2-base"
    folder.mkdir()
    shutil.copy(dinov2_dir / "config.json", folder / "config.json")
    torch.save(load_file(dinov2_dir / "model.safetensors"), folder / "pytorch_model.bin")
    msg = _error(folder)
    assert "lacks safetensors weights (it has pickled pytorch_model.bin weights only" in msg
    assert (
        f"AutoModel.from_pretrained('{folder}').save_pretrained('{folder}')\" writes "
        "model.safetensors" in msg
    )
    # the conversion the message gives works, and the folder then loads
    from transformers import AutoModel

    AutoModel.from_pretrained(str(folder)).save_pretrained(str(folder))
    assert Dinov2ImageEncoder.from_pretrained(str(folder), 28).out_dim == 16


def test_weights_of_another_model_under_a_dinov2_config(dinov2_dir, tmp_path):
    """transformers would initialise the missing tensors at random and only warn."""
    from safetensors.torch import load_file, save_file

    folder = tmp_path / "copy"
    shutil.copytree(dinov2_dir, folder)
    state = load_file(folder / "model.safetensors")
    save_file({f"other.{k}": v for k, v in state.items()}, folder / "model.safetensors")
    msg = _error(folder)
    assert f"weights at {str(folder)!r} lack 25 of the model's tensors" in msg
    assert "another model's weights?" in msg and "\n    hf download facebook/dinov2-base" in msg


def test_config_of_another_size_than_the_weights(dinov2_dir, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(dinov2_dir, folder)
    config = json.loads((folder / "config.json").read_text())
    config.update(hidden_size=32, intermediate_size=64)
    (folder / "config.json").write_text(json.dumps(config))
    msg = _error(folder)
    assert "config.json and the weights disagree on tensor shapes" in msg
    assert "\n    hf download facebook/dinov2-base" in msg


def test_image_size_the_weights_patch_size_cannot_take(dinov2_dir):
    """The recipe's check (tests/config/test_encoder_image_size.py) assumes 14; this is the
    loaded weights' own patch size."""
    with pytest.raises(
        ValueError,
        match=rf"weights {dinov2_dir} have patch size 14: predictor.encoders.image_size=30 is not "
        r"a multiple of it; set predictor.encoders.image_size=28 or 42",
    ):
        Dinov2ImageEncoder.from_pretrained(str(dinov2_dir), image_size=30)


@pytest.fixture
def offline_hub(tmp_path, monkeypatch):
    """HF_HUB_OFFLINE with an empty Hugging Face cache under tmp_path; returns the cache root.
    huggingface_hub reads both once, at import: its constants are patched too."""
    from huggingface_hub import constants

    cache = tmp_path / "hf" / "hub"
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", True)
    monkeypatch.setattr(constants, "HF_HOME", str(tmp_path / "hf"))
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(cache))
    return cache


def _cache(cache, src, *names, hub_id="facebook/dinov2-base"):
    """A Hugging Face cache entry of ``hub_id`` at revision 'abc' holding ``names`` of src."""
    repo = cache / f"models--{hub_id.replace('/', '--')}"
    (repo / "refs").mkdir(parents=True)
    (repo / "refs" / "main").write_text("abc")
    snapshot = repo / "snapshots" / "abc"
    snapshot.mkdir(parents=True)
    for name in names:
        shutil.copy(src / name, snapshot / name)
    return snapshot


def test_offline_default_hub_id_not_cached_says_pass_a_folder(offline_hub):
    with pytest.raises(WeightsFolderError) as info:
        check_dinov2_weights("facebook/dinov2-base")  # the default vision_weights
    msg = str(info.value)
    assert msg.startswith(
        "DINOv2 weights not found at 'facebook/dinov2-base': the hub is offline (HF_HUB_OFFLINE) "
        "and the Hugging Face cache does not hold them, so pass a local folder instead."
    )
    assert "set predictor.encoders.vision_weights=/path/to/dinov2-base" in msg


def test_offline_hub_id_half_cached_names_the_snapshot(offline_hub, dinov2_dir):
    snapshot = _cache(offline_hub, dinov2_dir, "config.json")  # weights never downloaded
    with pytest.raises(WeightsFolderError, match=f"{snapshot} is incomplete: it lacks the weights"):
        check_dinov2_weights("facebook/dinov2-base")


def test_offline_hub_id_fully_cached_loads(offline_hub, dinov2_dir):
    _cache(offline_hub, dinov2_dir, "config.json", "model.safetensors")
    image = Dinov2ImageEncoder.from_pretrained("facebook/dinov2-base", 28)
    assert image.identity()["source"] == "facebook/dinov2-base" and image.out_dim == 16


def test_check_encoder_weights_checks_only_what_the_config_loads(tmp_path, t5_dir):
    from motif_rl.config.predictor import EncoderConfig

    missing = str(tmp_path / "nowhere")
    check_encoder_weights(EncoderConfig(vision="cnn", vision_weights=missing, language="fixed"))
    with pytest.raises(WeightsFolderError, match="DINOv2 weights folder .*nowhere does not exist"):
        check_encoder_weights(EncoderConfig(vision_weights=missing, language="fixed"))
    with pytest.raises(WeightsFolderError, match="T5 encoder weights folder .*nowhere does not"):
        check_encoder_weights(EncoderConfig(vision="cnn", language="t5", language_weights=missing))
    check_encoder_weights(EncoderConfig(vision="cnn", language_weights=str(t5_dir)))
