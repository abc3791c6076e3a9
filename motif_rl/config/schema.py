"""Typed configuration: one dataclass per section, a comment on every field, checks in ``__post_init__``.

Layout of a recipe (later stages add their own sections next to ``tokenizer``)::

    RecipeConfig
    ├── name, seed, device
    ├── data:       DataConfig             dataset, allocation table + K, H_s, H_a, KTC
    └── tokenizer:  TokenizerStageConfig   Stage I
        ├── model:  TokenizerModelConfig   sizes of the VQ-VAE (paper Table 7, left)
        ├── loss:   TokenizerLossConfig    beta, lambda_nce, lambda_adv, switches
        └── train:  TrainConfig            optimiser / schedule / logging (paper Table 8)

Field comments are the help text; `valid_keys(RecipeConfig)` lists every dotted key.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from motif_rl.config.run import RunConfig
from motif_rl.config.train import TrainConfig
from motif_rl.policy.config import PolicyStageConfig
from motif_rl.predictor.config import PredictorStageConfig

ALLOCATION_VALUES = ("full", "few", "none")


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def _interleaved_allocation() -> dict[str, dict[str, str]]:
    """Paper Table 2a: each robot has two few-shot ("few") tasks, the rest are "full"."""
    tasks = ["PushCube", "PlaceSphere", "PullCube", "LiftPegUpright", "PickCube", "StackCube"]
    few = {
        "panda": {"PushCube", "PlaceSphere"},
        "xarm6": {"PullCube", "LiftPegUpright"},
        "widowxai": {"PickCube", "StackCube"},
    }
    return {
        robot: {t: ("few" if t in fewset else "full") for t in tasks}
        for robot, fewset in few.items()
    }


@dataclass
class DataConfig:
    """Where windows come from and how they are cut."""

    source: str = "synthetic"  # "synthetic" (generated motions, motif_rl.data.synthetic) or "demos" (trajectory files)
    dataset_dir: str = (
        "data/demos"  # folder with the demonstration files (used when source="demos")
    )
    allocation: dict[str, dict[str, str]] = field(
        default_factory=_interleaved_allocation
    )  # robot -> task -> "full" | "few" | "none" (paper Table 2a)
    shots: int = 5  # K: a "few" pair keeps its first K demonstrations (K in {1, 3, 5, 10, 50})
    full_demos: int = 50  # a "full" pair keeps its first this-many demonstrations
    window_size: int = 32  # H_s: steps in a Stage I pose window
    action_horizon: int = 16  # H_a: steps in an action chunk (Stages II/III)
    ktc: bool = (
        True  # kinematic trajectory canonicalisation (first-pose frame + workspace scale) on/off
    )
    val_fraction: float = 0.1  # share of each pair's episodes held out for validation and analysis
    num_workers: int = 0  # background loader processes (0 = load in the training process)
    synthetic_seed: int = (
        0  # seed of the generated dataset (source="synthetic"; independent of the run seed)
    )
    synthetic_min_steps: int = 40  # shortest generated episode (actions)
    synthetic_max_steps: int = 80  # longest generated episode (actions)
    synthetic_pose_noise: float = 0.002  # std of the noise added to generated TCP positions (m)

    def __post_init__(self):
        _check(
            self.source in ("synthetic", "demos"),
            f"data.source must be 'synthetic' or 'demos', got {self.source!r}",
        )
        _check(self.shots >= 1, f"data.shots (K) must be >= 1, got {self.shots}")
        _check(self.full_demos >= 1, f"data.full_demos must be >= 1, got {self.full_demos}")
        _check(
            self.window_size >= 2, f"data.window_size (H_s) must be >= 2, got {self.window_size}"
        )
        _check(
            self.action_horizon >= 1,
            f"data.action_horizon (H_a) must be >= 1, got {self.action_horizon}",
        )
        _check(
            0.0 <= self.val_fraction < 1.0,
            f"data.val_fraction must be in [0, 1), got {self.val_fraction}",
        )
        _check(self.num_workers >= 0, f"data.num_workers must be >= 0, got {self.num_workers}")
        _check(
            1 <= self.synthetic_min_steps <= self.synthetic_max_steps,
            f"need 1 <= data.synthetic_min_steps <= data.synthetic_max_steps, got {self.synthetic_min_steps}, {self.synthetic_max_steps}",
        )
        _check(
            self.synthetic_pose_noise >= 0,
            f"data.synthetic_pose_noise must be >= 0, got {self.synthetic_pose_noise}",
        )
        _check(
            bool(self.allocation),
            "data.allocation is empty: give robot -> task -> 'full'|'few'|'none'",
        )
        for robot, row in self.allocation.items():
            _check(
                isinstance(row, dict) and bool(row),
                f"data.allocation.{robot} must map task names to 'full'|'few'|'none'",
            )
            for task, kind in row.items():
                _check(
                    kind in ALLOCATION_VALUES,
                    f"data.allocation.{robot}.{task} must be 'full', 'few' or 'none', got {kind!r}",
                )


@dataclass
class TokenizerModelConfig:
    """Stage I VQ-VAE sizes (paper Table 7, left column). H_s comes from ``data.window_size``."""

    pose_dim: int = 9  # d_s: per-step pose features (3 canonical position + 6D rotation)
    d_model: int = 256  # width of the encoder/decoder Transformers
    latent_dim: int = 256  # d_e: width of a motif token and of a codebook vector
    num_tokens: int = 16  # M: motif tokens per window (must equal the conv stack's output length)
    codebook_size: int = 128  # K: number of codebook vectors
    encoder_layers: int = 4  # local-attention Transformer layers in the encoder
    decoder_layers: int = 4  # local-attention Transformer layers in the decoder
    num_heads: int = 8  # attention heads (encoder and decoder)
    ff_mult: int = 4  # feed-forward width = ff_mult * d_model
    dropout: float = 0.1  # dropout inside the Transformer layers
    conv_kernels: list[int] = field(
        default_factory=lambda: [5, 3]
    )  # kernel size of each downsampling Conv1d
    conv_strides: list[int] = field(
        default_factory=lambda: [2, 1]
    )  # stride of each downsampling Conv1d
    local_neighborhood: int = 8  # k: a step attends to steps t-k .. t+k
    num_embodiments: int = 3  # classes of the embodiment discriminator (robots in the registry)
    discriminator_hidden: int = 256  # hidden width of the embodiment discriminator MLP
    discriminator_depth: int = 2  # hidden layers of the embodiment discriminator MLP
    dead_code_threshold: float = (
        0.03  # a code is dead when its usage share < threshold / K (then re-seeded)
    )
    reinit_every: int = 50  # training steps between dead-code re-initialisations (0 = never)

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
            "num_embodiments",
            "discriminator_hidden",
        ):
            _check(
                getattr(self, name) >= 1,
                f"tokenizer.model.{name} must be >= 1, got {getattr(self, name)}",
            )
        _check(
            self.codebook_size >= 2,
            f"tokenizer.model.codebook_size must be >= 2, got {self.codebook_size}",
        )
        _check(
            self.d_model % self.num_heads == 0,
            f"tokenizer.model.d_model={self.d_model} must be divisible by num_heads={self.num_heads}",
        )
        _check(
            0.0 <= self.dropout < 1.0,
            f"tokenizer.model.dropout must be in [0, 1), got {self.dropout}",
        )
        _check(
            len(self.conv_kernels) == len(self.conv_strides) >= 1,
            f"tokenizer.model.conv_kernels {self.conv_kernels} and conv_strides {self.conv_strides} must be non-empty lists of the same length",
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


@dataclass
class TokenizerLossConfig:
    """Stage I objective L1 = L_vq + lambda_nce L_nce - lambda_adv L_adv (the minus sign via a GRL)."""

    beta: float = 0.25  # commitment weight in L_vq
    use_nce: bool = True  # progress-aware alignment term on/off (ablation "w/o L_nce")
    lambda_nce: float = 0.1  # weight of L_nce
    nce_sigma: float = (
        0.1  # sigma: progress tolerance in w_ij = 1[l_i = l_j] exp(-(|p_i - p_j| / sigma)^2)
    )
    nce_temperature: float = 0.1  # gamma: InfoNCE temperature on cosine similarities
    nce_label: str = "instruction"  # l: which label must match, "instruction" (paper) or "task"
    use_adv: bool = True  # embodiment-adversarial term on/off (ablation "w/o L_adv")
    lambda_adv: float = (
        0.1  # weight of L_adv (discriminator minimises it; the GRL makes the encoder maximise it)
    )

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

    model: TokenizerModelConfig = field(default_factory=TokenizerModelConfig)  # network sizes
    loss: TokenizerLossConfig = field(
        default_factory=TokenizerLossConfig
    )  # objective weights and switches
    train: TrainConfig = field(
        default_factory=_tokenizer_train_defaults
    )  # optimisation (batch 128, 20 epochs)


@dataclass
class RecipeConfig:
    """A whole run: data + one section per stage."""

    name: str = "custom"  # recipe name (recorded in checkpoints and run folders)
    seed: int = 0  # seeds torch, numpy, python and the window sampler
    device: str = "auto"  # "cpu", "cuda", "cuda:N" or "auto" (cuda when available)
    data: DataConfig = field(default_factory=DataConfig)  # dataset and windows
    tokenizer: TokenizerStageConfig = field(default_factory=TokenizerStageConfig)  # Stage I
    predictor: PredictorStageConfig = field(default_factory=PredictorStageConfig)  # Stage II
    policy: PolicyStageConfig = field(default_factory=PolicyStageConfig)  # Stage III
    run: RunConfig = field(
        default_factory=RunConfig
    )  # demos + evaluation around the stages (motif-rl run)

    def __post_init__(self):
        _check(
            self.device == "auto" or self.device == "cpu" or self.device.startswith("cuda"),
            f"device must be 'auto', 'cpu' or 'cuda[:N]', got {self.device!r}",
        )
        _check(self.seed >= 0, f"seed must be >= 0, got {self.seed}")
        m = self.tokenizer.model
        from motif_rl.tokenizer.shapes import conv_output_length  # light module: pure arithmetic

        length = conv_output_length(self.data.window_size, m.conv_kernels, m.conv_strides)
        _check(
            length == m.num_tokens,
            f"tokenizer.model.num_tokens={m.num_tokens} but the conv stack (kernels {m.conv_kernels}, strides "
            f"{m.conv_strides}) turns data.window_size={self.data.window_size} steps into {length} tokens: "
            "change num_tokens, the window size or the strides so they agree",
        )
