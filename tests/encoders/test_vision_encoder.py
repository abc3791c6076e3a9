import pytest
import torch

from motif_rl import keys
from motif_rl.encoders.vision import (
    Dinov2ImageEncoder,
    MultiCameraEncoder,
    SmallCNNImageEncoder,
    preprocess_images,
)


def _images(B=2, H=20, W=24, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (B, H, W, 3), generator=g, dtype=torch.uint8)


def test_preprocess_resizes_and_normalises():
    x = preprocess_images(_images(), 16)
    assert x.shape == (2, 3, 16, 16) and x.dtype == torch.float32
    white = preprocess_images(torch.full((1, 4, 4, 3), 255, dtype=torch.uint8), 4)
    assert torch.allclose(
        white[0, :, 0, 0],
        (1 - torch.tensor([0.485, 0.456, 0.406])) / torch.tensor([0.229, 0.224, 0.225]),
    )
    with pytest.raises(ValueError, match=r"\(B, H, W, 3\)"):
        preprocess_images(torch.zeros(2, 3, 8, 8), 8)


def test_cnn_two_cameras_give_tokens_per_camera_and_it_trains():
    enc = MultiCameraEncoder(
        SmallCNNImageEncoder(out_dim=12, channels=4, image_size=16), [keys.RGB_BASE, keys.RGB_WRIST]
    )
    tokens, mask = enc(_images(), _images(seed=1))
    assert tokens.shape == (2, 2 * 4, 12) and mask.all()  # (16 / 8)^2 = 4 tokens per camera
    assert not enc.frozen and all(p.requires_grad for p in enc.parameters())
    # the two cameras' tokens differ even for the same image (camera embedding + content)
    tokens.sum().backward()
    assert enc.image_encoder.net[0].weight.grad is not None


def test_dinov2_loads_from_a_local_folder_and_stays_frozen(dinov2_dir):
    image = Dinov2ImageEncoder.from_pretrained(str(dinov2_dir), image_size=28)
    enc = MultiCameraEncoder(image, [keys.RGB_BASE, keys.RGB_WRIST])
    enc.train()
    assert not image.backbone.module.training  # .train() on the parent does not wake the backbone
    assert not any(p.requires_grad for p in image.backbone.parameters())
    tokens, mask = enc(_images(), _images(seed=1))
    assert tokens.shape == (2, 2 * (1 + 4), 16) and mask.all()  # CLS + (28/14)^2 patches per camera
    ident = enc.identity()
    assert (
        ident["kind"] == "dinov2"
        and ident["cameras"] == [keys.RGB_BASE, keys.RGB_WRIST]
        and len(ident["params_sha256"]) == 64
    )
    # same weights -> same fingerprint; the fingerprint is of the loaded weights, not the path
    assert (
        Dinov2ImageEncoder.from_pretrained(str(dinov2_dir), 28).identity()["params_sha256"]
        == ident["params_sha256"]
    )


def test_dinov2_missing_weights_say_how_to_get_them(tmp_path, monkeypatch):
    with pytest.raises(
        FileNotFoundError, match="(?s)huggingface-cli download facebook/dinov2-base.*vision_weights"
    ):
        Dinov2ImageEncoder.from_pretrained(str(tmp_path / "missing"))
    # a hub id that is neither cached nor reachable (offline) fails the same way, before
    # transformers is asked (no raw hub traceback). huggingface_hub reads HF_HUB_OFFLINE / HF_HOME
    # once, at import: patch its constants too, or it would use the real cache and retry the
    # network for ~23 s before failing.
    from huggingface_hub import constants

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", True)
    monkeypatch.setattr(constants, "HF_HOME", str(tmp_path / "hf"))
    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "hf" / "hub"))
    with pytest.raises(
        FileNotFoundError,
        match="(?s)not found at 'facebook/dinov2-base': the hub is offline.*pass a local folder"
        r".*hf download facebook/dinov2-base.*vision_weights=",
    ):
        Dinov2ImageEncoder.from_pretrained("facebook/dinov2-base")
