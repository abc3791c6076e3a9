"""Stage II config sections (LeRobot style: a comment on every field, checks in ``__post_init__``).

    predictor:  PredictorStageConfig
    ├── encoders: EncoderConfig     which frozen/trained context encoders, where their weights are
    ├── model:    PerceiverConfig   the Perceiver resampler R_xi (paper Table 7, middle column)
    ├── train:    TrainConfig       optimisation (paper Table 8: batch 128, 30 epochs)
    └── tokenizer_checkpoint        the frozen Stage I checkpoint (or --tokenizer on the CLI)

Defaults are the paper's values; ``recipes/presets/cpu.yaml`` sets the cpu preset's section
(state observation + fixed instruction embedding, a narrow 2-layer resampler).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from motif_rl import keys
from motif_rl.config.train import TrainConfig
from motif_rl.config.validate import check as _check

VISION_OPTIONS = ("none", "cnn", "dinov2")
LANGUAGE_OPTIONS = ("none", "fixed", "minilm", "t5")


def _multiples_near(n: int, multiple: int) -> str:
    """'112 or 126': the multiples of ``multiple`` around ``n`` (the fix of a bad image size)."""
    below = n // multiple * multiple
    return " or ".join(str(v) for v in (below, below + multiple) if v >= multiple)


@dataclass
class EncoderConfig:
    """Context encoders: their tokens are concatenated into CONTEXT_TOKENS."""

    # task-state encoder (object/goal poses, base frame; trained, never sees joints); the cpu
    # default observation
    state: bool = False
    # hidden width of the task-state MLP
    state_hidden: int = 128
    # also give the TCP pose (end-effector, base frame) as one more state token
    state_include_tcp: bool = False
    # "dinov2" (frozen, paper), "cnn" (small CNN trained from scratch) or "none"
    vision: str = "dinov2"
    # DINOv2 weights: a local folder (save_pretrained layout) or a hub id
    vision_weights: str = "facebook/dinov2-base"
    # image keys, one token set per camera
    cameras: list[str] = field(default_factory=lambda: [keys.RGB_BASE, keys.RGB_WRIST])
    # images are resized to image_size x image_size (DINOv2: multiple of 14; CNN: of 8)
    image_size: int = 224
    # width of the CNN's first conv (vision="cnn")
    cnn_channels: int = 32
    # "t5" (frozen, paper), "minilm" (packaged sentence encoder), "fixed" (per-instruction vector)
    # or "none"
    language: str = "t5"
    # T5 weights: a local folder (save_pretrained layout) or a hub id
    language_weights: str = "google-t5/t5-base"
    # width of the fixed per-instruction embedding (language="fixed")
    fixed_dim: int = 64
    # D_c: every encoder's tokens are projected to this width (Stage III cross-attends to them)
    context_dim: int = 512

    def __post_init__(self):
        _check(
            self.vision in VISION_OPTIONS,
            f"predictor.encoders.vision must be one of {VISION_OPTIONS}, got {self.vision!r}",
        )
        _check(
            self.language in LANGUAGE_OPTIONS,
            f"predictor.encoders.language must be one of {LANGUAGE_OPTIONS}, got {self.language!r}",
        )
        _check(
            self.state or self.vision != "none",
            "the predictor needs an observation: set predictor.encoders.state=true or "
            "vision=cnn|dinov2",
        )
        _check(
            self.vision == "none" or bool(self.cameras),
            "predictor.encoders.cameras is empty but vision is on: list camera keys, e.g. "
            "[rgb_base, rgb_wrist]",
        )
        _check(
            all(c in (keys.RGB_BASE, keys.RGB_WRIST) for c in self.cameras),
            f"predictor.encoders.cameras must be among {[keys.RGB_BASE, keys.RGB_WRIST]}, got "
            f"{self.cameras}",
        )
        for kind, multiple, why in (("cnn", 8, "3 stride-2 convs"), ("dinov2", 14, "patch size")):
            _check(
                self.vision != kind or self.image_size % multiple == 0,
                f"vision={kind} needs predictor.encoders.image_size a multiple of {multiple} "
                f"({why}), got {self.image_size}: set predictor.encoders.image_size="
                f"{_multiples_near(self.image_size, multiple)}. Images are resized to image_size "
                "before the encoder, so the cameras' own resolution may stay as it is",
            )
        for name in ("state_hidden", "image_size", "cnn_channels", "fixed_dim", "context_dim"):
            _check(
                getattr(self, name) >= 1,
                f"predictor.encoders.{name} must be >= 1, got {getattr(self, name)}",
            )


@dataclass
class PerceiverConfig:
    """Perceiver resampler R_xi (paper Table 7, middle column). Output width = the tokenizer's
    d_e."""

    # width of the latents
    dim: int = 512
    # cross-attention + feed-forward layers
    depth: int = 6
    # attention heads
    heads: int = 8
    # width of one head
    dim_head: int = 64
    # M: learned latents = predicted motif tokens (must equal the tokenizer's M)
    num_latents: int = 16
    # feed-forward width = ff_mult * dim
    ff_mult: int = 4

    def __post_init__(self):
        for name in ("dim", "depth", "heads", "dim_head", "num_latents", "ff_mult"):
            _check(
                getattr(self, name) >= 1,
                f"predictor.model.{name} must be >= 1, got {getattr(self, name)}",
            )


def _predictor_train_defaults() -> TrainConfig:
    return TrainConfig(batch_size=128, epochs=30)


@dataclass
class PredictorStageConfig:
    """Stage II: the multimodal motif predictor."""

    # context encoders
    encoders: EncoderConfig = field(default_factory=EncoderConfig)
    # resampler sizes
    model: PerceiverConfig = field(default_factory=PerceiverConfig)
    # optimisation (batch 128, 30 epochs)
    train: TrainConfig = field(default_factory=_predictor_train_defaults)
    # frozen Stage I checkpoint dir or run dir ("" = give --tokenizer on the command line)
    tokenizer_checkpoint: str = ""
    # held-out windows scored at the end of training (MSE, code accuracy; Full vs Few)
    eval_windows: int = 2048
