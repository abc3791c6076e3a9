"""Stage II config sections (LeRobot style: a comment on every field, checks in ``__post_init__``).

    predictor:  PredictorStageConfig
    ├── encoders: EncoderConfig     which frozen/trained context encoders, where their weights are
    ├── model:    PerceiverConfig   the Perceiver resampler R_xi (paper Table 7, middle column)
    ├── train:    TrainConfig       optimisation (paper Table 8: batch 128, 30 epochs)
    └── tokenizer_checkpoint        the frozen Stage I checkpoint (or --tokenizer on the CLI)

Defaults are the paper's values; ``PRESETS["cpu"]`` is the cpu preset's section (state
observation + fixed instruction embedding, a narrow 2-layer resampler).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from motif_rl import keys
from motif_rl.config.train import TrainConfig

VISION_OPTIONS = ("none", "cnn", "dinov2")
LANGUAGE_OPTIONS = ("none", "fixed", "minilm", "t5")


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


@dataclass
class EncoderConfig:
    """Context encoders: their tokens are concatenated into CONTEXT_TOKENS."""

    state: bool = False  # task-state encoder (object/goal poses, base frame; trained, never sees joints); the cpu default observation
    state_hidden: int = 128  # hidden width of the task-state MLP
    state_include_tcp: bool = (
        False  # also give the TCP pose (end-effector, base frame) as one more state token
    )
    vision: str = (
        "dinov2"  # "dinov2" (frozen, paper), "cnn" (small CNN trained from scratch) or "none"
    )
    vision_weights: str = "facebook/dinov2-base"  # DINOv2 weights: a local folder (save_pretrained layout) or a hub id
    cameras: list[str] = field(
        default_factory=lambda: [keys.RGB_BASE, keys.RGB_WRIST]
    )  # image keys, one token set per camera
    image_size: int = (
        224  # images are resized to image_size x image_size (DINOv2: multiple of 14; CNN: of 8)
    )
    cnn_channels: int = 32  # width of the CNN's first conv (vision="cnn")
    language: str = "t5"  # "t5" (frozen, paper), "minilm" (packaged sentence encoder), "fixed" (per-instruction vector) or "none"
    language_weights: str = (
        "google-t5/t5-base"  # T5 weights: a local folder (save_pretrained layout) or a hub id
    )
    fixed_dim: int = 64  # width of the fixed per-instruction embedding (language="fixed")
    context_dim: int = 512  # D_c: every encoder's tokens are projected to this width (Stage III cross-attends to them)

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
            "the predictor needs an observation: set predictor.encoders.state=true or vision=cnn|dinov2",
        )
        _check(
            self.vision == "none" or bool(self.cameras),
            "predictor.encoders.cameras is empty but vision is on: list camera keys, e.g. [rgb_base, rgb_wrist]",
        )
        _check(
            all(c in (keys.RGB_BASE, keys.RGB_WRIST) for c in self.cameras),
            f"predictor.encoders.cameras must be among {[keys.RGB_BASE, keys.RGB_WRIST]}, got {self.cameras}",
        )
        _check(
            self.vision != "cnn" or self.image_size % 8 == 0,
            f"vision=cnn needs predictor.encoders.image_size divisible by 8, got {self.image_size}",
        )
        for name in ("state_hidden", "image_size", "cnn_channels", "fixed_dim", "context_dim"):
            _check(
                getattr(self, name) >= 1,
                f"predictor.encoders.{name} must be >= 1, got {getattr(self, name)}",
            )


@dataclass
class PerceiverConfig:
    """Perceiver resampler R_xi (paper Table 7, middle column). Output width = the tokenizer's d_e."""

    dim: int = 512  # width of the latents
    depth: int = 6  # cross-attention + feed-forward layers
    heads: int = 8  # attention heads
    dim_head: int = 64  # width of one head
    num_latents: int = (
        16  # M: learned latents = predicted motif tokens (must equal the tokenizer's M)
    )
    ff_mult: int = 4  # feed-forward width = ff_mult * dim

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

    encoders: EncoderConfig = field(default_factory=EncoderConfig)  # context encoders
    model: PerceiverConfig = field(default_factory=PerceiverConfig)  # resampler sizes
    train: TrainConfig = field(
        default_factory=_predictor_train_defaults
    )  # optimisation (batch 128, 30 epochs)
    tokenizer_checkpoint: str = (
        ""  # frozen Stage I checkpoint dir or run dir ("" = give --tokenizer on the command line)
    )
    eval_windows: int = (
        2048  # held-out windows scored at the end of training (MSE, code accuracy; Full vs Few)
    )


# The recipe ``predictor:`` sections of the two presets (merged over the dataclass defaults).
PRESETS: dict[str, dict] = {
    "paper": {},
    "cpu": {
        # state_include_tcp: without the gripper's pose the pre-grasp task state is the same at every
        # step, so the phase is unobservable (held-out loss_pred 8.0 vs 4.7 with it, docs/predictor.md)
        "encoders": {
            "state": True,
            "state_include_tcp": True,
            "vision": "none",
            "language": "fixed",
            "fixed_dim": 32,
            "context_dim": 64,
            "state_hidden": 64,
        },
        "model": {"dim": 64, "depth": 2, "heads": 4, "dim_head": 16},
        "train": {
            "epochs": 6,
            "lr": 1.0e-3,
            "num_threads": 1,
        },  # ~1800 steps on the synthetic 18-pair set: 6.5 min on 2 shared cores
    },
}
