"""Image context: each camera image -> patch tokens; cameras concatenated.

    RGB_BASE, RGB_WRIST (B, H, W, 3) uint8
      -> float in [0, 1], resize to image_size, ImageNet mean/std      (preprocess_images)
      -> per camera: image encoder -> (B, P, D)   + camera embedding (C, D)
      -> tokens (B, C * P, D), mask all True

Image encoders (``forward(pixels (B, 3, S, S)) -> (B, P, D)``):
- ``Dinov2ImageEncoder``: DINOv2 through ``transformers`` (CLS + patch tokens of the last
  layer), FROZEN; weights from a local folder or the hub (``facebook/dinov2-base``).
- ``SmallCNNImageEncoder``: 3 strided convs -> (S/8)^2 tokens + learned positions, for the
  cpu preset; trained with the predictor (a frozen random CNN would be a poor feature).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from motif_rl.encoders.frozen import (
    FrozenBackbone,
    check_weights,
    load_pretrained,
    state_sha256,
    weights_fix,
)

DINOV2_HUB_ID = "facebook/dinov2-base"
# (what, hub id, config key, CPU alternative): the words of every DINOv2 weights error
DINOV2_NAMES = (
    "DINOv2",
    DINOV2_HUB_ID,
    "predictor.encoders.vision_weights",
    "predictor.encoders.vision=cnn (trained from scratch) or the state observation",
)
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def preprocess_images(images: torch.Tensor, size: int) -> torch.Tensor:
    """(B, H, W, 3) uint8 (or float in [0, 1]) -> (B, 3, size, size) ImageNet-normalised float."""
    if images.dim() != 4 or images.shape[-1] != 3:
        raise ValueError(f"images must be (B, H, W, 3), got shape {tuple(images.shape)}")
    x = images.permute(0, 3, 1, 2).float()
    if images.dtype == torch.uint8:
        x = x / 255.0
    if x.shape[-2:] != (size, size):
        x = F.interpolate(
            x, size=(size, size), mode="bilinear", antialias=True, align_corners=False
        )
    mean = x.new_tensor(IMAGENET_MEAN)[:, None, None]
    std = x.new_tensor(IMAGENET_STD)[:, None, None]
    return (x - mean) / std


class SmallCNNImageEncoder(nn.Module):
    """(B, 3, S, S) -> (B, (S/8)^2, D): conv(3->c, s2) - conv(c->2c, s2) - conv(2c->D, s2) +
    positions."""

    frozen = False

    def __init__(self, out_dim: int, channels: int = 32, image_size: int = 64):
        super().__init__()
        if image_size % 8:
            raise ValueError(f"the CNN needs image_size divisible by 8, got {image_size}")
        self.out_dim, self.image_size = out_dim, image_size
        self.net = nn.Sequential(
            nn.Conv2d(3, channels, 5, stride=2, padding=2),
            nn.GELU(),
            nn.Conv2d(channels, 2 * channels, 3, stride=2, padding=1),
            nn.GELU(),
            nn.Conv2d(2 * channels, out_dim, 3, stride=2, padding=1),
        )
        self.position = nn.Parameter(torch.randn((image_size // 8) ** 2, out_dim) * 0.02)

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        return self.net(pixels).flatten(2).transpose(1, 2) + self.position  # (B, P, D)

    def identity(self) -> dict:
        return {"kind": "cnn", "trained": True, "image_size": self.image_size}


def check_dinov2_weights(name_or_path: str) -> None:
    """Pre-flight of ``predictor.encoders.vision_weights`` (a folder or a hub id; reads no
    weights): raises ``WeightsFolderError`` naming the folder, what it lacks and the fix."""
    check_weights(name_or_path, *DINOV2_NAMES, model_type="dinov2")


class Dinov2ImageEncoder(nn.Module):
    """Frozen DINOv2: (B, 3, S, S) -> (B, 1 + (S/14)^2, hidden) last-layer tokens."""

    frozen = True

    def __init__(self, model: nn.Module, image_size: int = 224, source: str = ""):
        super().__init__()
        patch = int(getattr(model.config, "patch_size", 14))
        if image_size % patch:
            below = image_size // patch * patch
            near = " or ".join(str(v) for v in (below, below + patch) if v >= patch)
            raise ValueError(
                f"the DINOv2 weights {source or '(given model)'} have patch size {patch}: "
                f"predictor.encoders.image_size={image_size} is not a multiple of it; set "
                f"predictor.encoders.image_size={near}"
            )
        self.backbone = FrozenBackbone(model)
        self.out_dim, self.image_size, self.source = (
            int(model.config.hidden_size),
            image_size,
            source,
        )
        self._sha = state_sha256(model)

    @classmethod
    def from_pretrained(
        cls, name_or_path: str = DINOV2_HUB_ID, image_size: int = 224
    ) -> Dinov2ImageEncoder:
        # before the import below, which alone takes seconds
        source, _ = check_weights(name_or_path, *DINOV2_NAMES, model_type="dinov2")
        from transformers import Dinov2Model

        fix = weights_fix(*DINOV2_NAMES[1:])
        model = load_pretrained(Dinov2Model, source, DINOV2_NAMES[0], fix, strict=True)
        return cls(model, image_size, source=name_or_path)

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        return self.backbone(pixel_values=pixels).last_hidden_state  # (B, 1 + P, hidden)

    def identity(self) -> dict:
        return {
            "kind": "dinov2",
            "source": self.source,
            "params_sha256": self._sha,
            "image_size": self.image_size,
            "dim": self.out_dim,
        }


class MultiCameraEncoder(nn.Module):
    """``forward(*images (B, H, W, 3) one per camera)
    -> (tokens (B, C * P, D), mask (B, C * P))``."""

    def __init__(self, image_encoder: nn.Module, cameras: list[str]):
        super().__init__()
        if not cameras:
            raise ValueError("vision needs at least one camera key (e.g. rgb_base, rgb_wrist)")
        self.image_encoder, self.in_keys = image_encoder, list(cameras)
        self.out_dim, self.frozen = image_encoder.out_dim, image_encoder.frozen
        self.camera = nn.Parameter(
            torch.zeros(len(cameras), self.out_dim)
        )  # which camera a token came from

    def forward(self, *images: torch.Tensor):
        size = self.image_encoder.image_size
        B = images[0].shape[0]
        pixels = torch.cat(
            [preprocess_images(img, size) for img in images]
        )  # (C * B, 3, S, S): one encoder pass
        tokens = self.image_encoder(pixels)  # (C * B, P, D)
        tokens = tokens.view(len(images), B, *tokens.shape[1:]) + self.camera[:, None, None, :]
        tokens = tokens.transpose(0, 1).reshape(B, -1, self.out_dim)  # (B, C * P, D)
        return tokens, torch.ones(tokens.shape[:2], dtype=torch.bool, device=tokens.device)

    def identity(self) -> dict:
        return {**self.image_encoder.identity(), "cameras": list(self.in_keys)}
