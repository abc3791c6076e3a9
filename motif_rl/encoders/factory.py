"""Build the context encoders a recipe's ``predictor.encoders`` section asks for, and check
beforehand that their pretrained weights are there (``check_encoder_weights``)."""

from __future__ import annotations

import torch

from motif_rl.encoders.context import ContextEncoder
from motif_rl.encoders.language import InstructionEncoder, check_t5_weights, instruction_texts
from motif_rl.encoders.state import TaskStateEncoder
from motif_rl.encoders.vision import (
    Dinov2ImageEncoder,
    MultiCameraEncoder,
    SmallCNNImageEncoder,
    check_dinov2_weights,
)


def check_encoder_weights(cfg) -> None:
    """Fail now, before anything is trained or written, when ``cfg`` (an ``EncoderConfig``)
    names pretrained weights that will not load: an incomplete local folder, or a hub id that an
    offline machine's cache lacks (``motif_rl.encoders.frozen.check_weights``; reads no weights,
    imports no transformers). Raises ``WeightsFolderError`` (a FileNotFoundError and ValueError).
    """
    if cfg.vision == "dinov2":
        check_dinov2_weights(cfg.vision_weights)
    if cfg.language == "t5":
        check_t5_weights(cfg.language_weights)


def build_context_encoder(
    cfg,
    *,
    texts: dict[int, str] | None = None,
    language_cache: tuple[torch.Tensor, torch.Tensor, dict] | None = None,
    language_model=None,
    vision_model: torch.nn.Module | None = None,
) -> ContextEncoder:
    """A :class:`ContextEncoder` for ``cfg`` (an ``EncoderConfig``).

    texts: the instruction set (default: one per task of ``envs/tasks``).
    language_cache: (table, mask, identity) of an already-encoded set (from a checkpoint):
        no text model is loaded.
    language_model / vision_model: already-built models (tests, benchmarks) instead of loading
        ``language_weights`` / ``vision_weights``.
    """
    parts = {}
    if cfg.state:
        parts["state"] = TaskStateEncoder(
            cfg.context_dim, cfg.state_hidden, include_tcp=cfg.state_include_tcp
        )
    if cfg.vision == "cnn":
        parts["vision"] = MultiCameraEncoder(
            SmallCNNImageEncoder(cfg.context_dim, cfg.cnn_channels, cfg.image_size), cfg.cameras
        )
    elif cfg.vision == "dinov2":
        image = (
            Dinov2ImageEncoder(vision_model, cfg.image_size, source="(given model)")
            if vision_model is not None
            else Dinov2ImageEncoder.from_pretrained(cfg.vision_weights, cfg.image_size)
        )
        parts["vision"] = MultiCameraEncoder(image, cfg.cameras)
    if cfg.language != "none":
        texts = texts if texts is not None else instruction_texts()
        if language_cache is not None:
            table, mask, ident = language_cache
            ident = {
                k: v for k, v in ident.items() if k not in ("instructions", "instructions_sha256")
            }
            parts["language"] = InstructionEncoder(table, mask, texts, ident)
        else:
            parts["language"] = InstructionEncoder.build(
                cfg.language,
                texts,
                dim=cfg.fixed_dim,
                weights=cfg.language_weights,
                model=language_model,
            )
    return ContextEncoder(parts, cfg.context_dim)
