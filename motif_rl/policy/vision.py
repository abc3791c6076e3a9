"""The policy's own view of the scene from its cameras (``policy.model.context`` with "images").

    RGB_BASE, RGB_WRIST (B, H, W, 3) uint8       (``policy.model.image_cameras``, in that order)
      -> training only: a random shift of up to image_shift pixels (at image_size) per image
      -> resize to image_size, ImageNet mean / std            (motif_rl.encoders.vision)
      -> per camera: SmallCNN -> (B, P, D_c) + camera embedding, P = (image_size / 8)^2
      -> Linear -> tokens (B, C * P, D_c), mask (B, C * P) all True

Unlike the Stage II context encoder, frozen after its motif regression, this CNN is trained by
the flow loss, as the paper trains the projections after its frozen DINOv2 with the policy. With
``image_init="stage2"`` it starts as a copy of the Stage II CNN and its projection (the same
architecture: ``predictor.encoders.vision=cnn`` with the same cameras, size and channels); with
"scratch" from random weights. It reads pixels only: no object poses, no joint values.

``image_shift`` > 0 is the random-shift augmentation of image-based RL and BC (DrQ, Kostrikov
et al. 2020: pad by the shift with the border pixels, crop back at a random offset; the
image-based Diffusion Policy's random crop plays the same role): in training mode only, so
rollouts see the images as rendered.
"""

from __future__ import annotations

import torch
from torch import nn

from motif_rl.encoders.vision import MultiCameraEncoder, SmallCNNImageEncoder


class ImageTokens(nn.Module):
    """``forward(*images (B, H, W, 3), one per camera) -> (tokens (B, C*P, D), mask (B, C*P))``."""

    def __init__(
        self, out_dim: int, cameras: list[str], image_size: int, channels: int, shift: int = 0
    ):
        super().__init__()
        self.cameras, self.image_size, self.shift = list(cameras), image_size, shift
        self.encoder = MultiCameraEncoder(
            SmallCNNImageEncoder(out_dim, channels, image_size), self.cameras
        )
        self.proj = nn.Linear(out_dim, out_dim)

    def forward(self, *images: torch.Tensor):
        if len(images) != len(self.cameras):
            raise ValueError(
                f"the policy's image encoder reads {len(self.cameras)} cameras {self.cameras}, "
                f"got {len(images)} images"
            )
        if self.training and self.shift > 0:
            images = tuple(random_shift(x, self.shift, self.image_size) for x in images)
        tokens, mask = self.encoder(*images)
        return self.proj(tokens), mask

    @torch.no_grad()
    def copy_from_stage2(self, context_encoder: nn.Module) -> None:
        """Start from the Stage II context encoder's CNN and projection (``image_init=stage2``);
        ValueError naming the fix when that encoder has no CNN of this shape and these cameras."""
        parts = getattr(context_encoder, "parts", {})
        vision = dict(parts).get("vision")  # an nn.ModuleDict has no .get
        image = getattr(vision, "image_encoder", None)
        fix = (
            "set policy.model.image_cameras / image_size / image_channels to the Stage II "
            "predictor's predictor.encoders.cameras / image_size / cnn_channels, or "
            "policy.model.image_init=scratch"
        )
        if not isinstance(image, SmallCNNImageEncoder):
            raise ValueError(
                "policy.model.image_init=stage2 copies the Stage II CNN, but the Stage II context "
                "encoder has "
                + ("no vision encoder" if vision is None else "a frozen pretrained one, not a CNN")
                + ": use policy.model.image_init=scratch (or a predictor with "
                "predictor.encoders.vision=cnn)"
            )
        if list(vision.in_keys) != self.cameras:
            raise ValueError(
                f"policy.model.image_init=stage2: the Stage II CNN reads {list(vision.in_keys)}, "
                f"policy.model.image_cameras is {self.cameras}: {fix}"
            )
        own = self.encoder.state_dict()
        theirs = vision.state_dict()
        if {k: v.shape for k, v in own.items()} != {k: v.shape for k, v in theirs.items()}:
            raise ValueError(
                f"policy.model.image_init=stage2: the Stage II CNN (image_size "
                f"{image.image_size}) has other shapes than the policy's (image_size "
                f"{self.encoder.image_encoder.image_size}): {fix}"
            )
        self.encoder.load_state_dict(theirs)
        self.proj.load_state_dict(context_encoder.proj["vision"].state_dict())


def random_shift(images: torch.Tensor, shift: int, image_size: int) -> torch.Tensor:
    """(B, H, W, 3) -> the same shape, each image moved by its own random offset of up to
    ``shift`` pixels at ``image_size`` (``shift * H / image_size`` at the input's resolution),
    the border pixels repeated into the gap (torch's global RNG: seeded and resumed with
    training)."""
    B, H, W, _ = images.shape
    pad = max(1, round(shift * H / image_size))
    x = images.permute(0, 3, 1, 2)  # (B, 3, H, W)
    padded = torch.nn.functional.pad(x.float(), (pad, pad, pad, pad), mode="replicate")
    dy, dx = torch.randint(0, 2 * pad + 1, (2, B)).tolist()
    out = torch.stack(
        [padded[b, :, dy[b] : dy[b] + H, dx[b] : dx[b] + W] for b in range(B)]
    )  # a loop over B crops: a few slices per batch, no grid_sample resampling
    return out.to(images.dtype).permute(0, 2, 3, 1)
