"""The ``tokenizer:`` section (Stage I): VQ-VAE sizes, objective weights, optimisation.

tokenizer:  TokenizerStageConfig
├── model:  TokenizerModelConfig   sizes of the VQ-VAE (paper Table 7, left)
├── loss:   TokenizerLossConfig    beta, lambda_nce, lambda_adv, switches
└── train:  TrainConfig            optimiser / schedule / logging (paper Table 8)
"""

from __future__ import annotations

from dataclasses import dataclass, field

from motif_rl.config.train import TrainConfig
from motif_rl.config.validate import check as _check


def conv_output_length(length: int, kernels: list[int], strides: list[int]) -> int:
    """Steps left after Conv1d layers with 'same' padding ``k // 2``: H_s -> M.

    Each layer maps ``L -> floor((L + 2 (k // 2) - k) / s) + 1``; e.g. 32 -> 16 -> 16 for
    kernels [5, 3], strides [2, 1].
    """
    for k, s in zip(kernels, strides):
        length = (length + 2 * (k // 2) - k) // s + 1
    return length


@dataclass
class TokenizerModelConfig:
    """Stage I VQ-VAE sizes (paper Table 7, left column). H_s comes from ``data.window_size``."""

    # d_s: per-step pose features (3 canonical position + 6D rotation)
    pose_dim: int = 9
    # append the gripper state in [-1, 1] (+1 open, -1 closed; from the commanded gripper
    # action) to every window step: steps have pose_dim + 1 values (the released code's 8-D
    # pose + gripper state). Off = the paper's pose-only windows; on is not yet measured
    gripper_channel: bool = False
    # width of the encoder/decoder Transformers
    d_model: int = 256
    # d_e: width of a motif token and of a codebook vector
    latent_dim: int = 256
    # M: motif tokens per window (must equal the conv stack's output length)
    num_tokens: int = 16
    # K: number of codebook vectors
    codebook_size: int = 128
    # local-attention Transformer layers in the encoder
    encoder_layers: int = 4
    # local-attention Transformer layers in the decoder
    decoder_layers: int = 4
    # attention heads (encoder and decoder)
    num_heads: int = 8
    # feed-forward width = ff_mult * d_model
    ff_mult: int = 4
    # dropout inside the Transformer layers
    dropout: float = 0.1
    # kernel size of each downsampling Conv1d
    conv_kernels: list[int] = field(default_factory=lambda: [5, 3])
    # stride of each downsampling Conv1d
    conv_strides: list[int] = field(default_factory=lambda: [2, 1])
    # k: a step attends to steps t-k .. t+k
    local_neighborhood: int = 8
    # classes of the embodiment discriminator: 0 = the robots of the training data (derived
    # from data.allocation, the usual choice); any other value must equal that count
    num_embodiments: int = 0
    # hidden width of the embodiment discriminator MLP
    discriminator_hidden: int = 256
    # hidden layers of the embodiment discriminator MLP
    discriminator_depth: int = 2
    # a code is dead when its usage share < threshold / K (then re-seeded)
    dead_code_threshold: float = 0.03
    # training steps between dead-code re-initialisations (0 = never)
    reinit_every: int = 50

    @property
    def step_dim(self) -> int:
        """Values per window step the tokenizer reads and reconstructs: pose_dim (+ 1 gripper)."""
        return self.pose_dim + int(self.gripper_channel)

    def __post_init__(self):
        for name in (
            "pose_dim",
            "d_model",
            "latent_dim",
            "num_tokens",
            "encoder_layers",
            "decoder_layers",
            "num_heads",
            "ff_mult",
            "discriminator_hidden",
        ):
            _check(
                getattr(self, name) >= 1,
                f"tokenizer.model.{name} must be >= 1, got {getattr(self, name)}",
            )
        _check(
            isinstance(self.gripper_channel, bool),
            f"tokenizer.model.gripper_channel must be true or false, got {self.gripper_channel!r}",
        )
        _check(
            self.num_embodiments >= 0,
            "tokenizer.model.num_embodiments must be >= 0 (0 = derived from the data's robots), "
            f"got {self.num_embodiments}",
        )
        _check(
            self.codebook_size >= 2,
            f"tokenizer.model.codebook_size must be >= 2, got {self.codebook_size}",
        )
        _check(
            self.d_model % self.num_heads == 0,
            f"tokenizer.model.d_model={self.d_model} must be divisible by "
            f"num_heads={self.num_heads}",
        )
        _check(
            0.0 <= self.dropout < 1.0,
            f"tokenizer.model.dropout must be in [0, 1), got {self.dropout}",
        )
        _check(
            len(self.conv_kernels) == len(self.conv_strides) >= 1,
            f"tokenizer.model.conv_kernels {self.conv_kernels} and conv_strides "
            f"{self.conv_strides} must be non-empty lists of the same length",
        )
        _check(
            all(k % 2 == 1 and k >= 1 for k in self.conv_kernels),
            f"tokenizer.model.conv_kernels must be odd (same padding), got {self.conv_kernels}",
        )
        _check(
            all(s >= 1 for s in self.conv_strides),
            f"tokenizer.model.conv_strides must be >= 1, got {self.conv_strides}",
        )
        _check(
            self.local_neighborhood >= 0,
            f"tokenizer.model.local_neighborhood must be >= 0, got {self.local_neighborhood}",
        )
        _check(
            self.discriminator_depth >= 0,
            f"tokenizer.model.discriminator_depth must be >= 0, got {self.discriminator_depth}",
        )
        _check(
            self.dead_code_threshold >= 0,
            f"tokenizer.model.dead_code_threshold must be >= 0, got {self.dead_code_threshold}",
        )
        _check(
            self.reinit_every >= 0,
            f"tokenizer.model.reinit_every must be >= 0, got {self.reinit_every}",
        )


def allocated_robots(allocation: dict[str, dict[str, str]]) -> list[str]:
    """Robots with at least one "few"/"full" task in ``allocation``: the training data's robots,
    in robot-table order (``motif_rl.embodiment``; unregistered names last, as given)."""
    from motif_rl.embodiment import list_embodiments

    used = [r for r, row in allocation.items() if any(k != "none" for k in row.values())]
    table = list_embodiments()
    return [r for r in table if r in used] + [r for r in used if r not in table]


def discriminator_classes(
    model: TokenizerModelConfig, allocation: dict[str, dict[str, str]]
) -> list[str]:
    """The robots the embodiment discriminator tells apart (class i = robot i of the list):
    the training data's robots. ``model.num_embodiments`` 0 takes their count; another value
    that differs is an error naming both (checked before any data is read)."""
    robots = allocated_robots(allocation)
    _check(bool(robots), "data.allocation trains on no robot (every pair is 'none')")
    _check(
        model.num_embodiments in (0, len(robots)),
        f"tokenizer.model.num_embodiments={model.num_embodiments}, but data.allocation trains "
        f"on {len(robots)} robots ({', '.join(robots)}): the discriminator classifies the "
        "training data's robots; drop the override (0 = derived) or change data.allocation",
    )
    return robots


@dataclass
class TokenizerLossConfig:
    """Stage I objective L1 = L_vq + lambda_nce L_nce - lambda_adv L_adv (the minus sign via a
    GRL)."""

    # commitment weight in L_vq
    beta: float = 0.25
    # progress-aware alignment term on/off (ablation "w/o L_nce")
    use_nce: bool = True
    # weight of L_nce
    lambda_nce: float = 0.1
    # sigma: progress tolerance in w_ij = 1[l_i = l_j] exp(-(|p_i - p_j| / sigma)^2)
    nce_sigma: float = 0.1
    # gamma: InfoNCE temperature on cosine similarities
    nce_temperature: float = 0.1
    # l: which label must match, "instruction" (paper) or "task"
    nce_label: str = "instruction"
    # embodiment-adversarial term on/off (ablation "w/o L_adv")
    use_adv: bool = True
    # weight of L_adv (discriminator minimises it; the GRL makes the encoder maximise it)
    lambda_adv: float = 0.1

    def __post_init__(self):
        _check(self.beta >= 0, f"tokenizer.loss.beta must be >= 0, got {self.beta}")
        _check(
            self.lambda_nce >= 0 and self.lambda_adv >= 0,
            "tokenizer.loss.lambda_nce and lambda_adv must be >= 0",
        )
        _check(self.nce_sigma > 0, f"tokenizer.loss.nce_sigma must be > 0, got {self.nce_sigma}")
        _check(
            self.nce_temperature > 0,
            f"tokenizer.loss.nce_temperature must be > 0, got {self.nce_temperature}",
        )
        _check(
            self.nce_label in ("instruction", "task"),
            f"tokenizer.loss.nce_label must be 'instruction' or 'task', got {self.nce_label!r}",
        )


def _tokenizer_train_defaults() -> TrainConfig:
    return TrainConfig(batch_size=128, epochs=20)


@dataclass
class TokenizerStageConfig:
    """Stage I: action-motif tokenizer."""

    # network sizes
    model: TokenizerModelConfig = field(default_factory=TokenizerModelConfig)
    # objective weights and switches
    loss: TokenizerLossConfig = field(default_factory=TokenizerLossConfig)
    # optimisation (batch 128, 20 epochs)
    train: TrainConfig = field(default_factory=_tokenizer_train_defaults)
