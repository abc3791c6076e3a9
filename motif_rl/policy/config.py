"""Stage III configuration: one dataclass per section, a comment on every field, checks in ``__post_init__``.

    PolicyStageConfig                      recipe section ``policy:``
    ├── motif: "predicted" | "none" | "ground_truth"
    ├── model:  PolicyModelConfig          DiT + projector sizes (paper Table 7, right column)
    ├── flow:   FlowConfig                 flow-matching time distribution and integrator
    ├── actor:  ActorConfig                chunk execution at rollout time
    └── train:  TrainConfig                optimisation (paper Table 8: batch 64, 60 epochs)

``paper_policy_config()`` / ``cpu_policy_config()`` are the two presets' values; the
``policy:`` sections of ``recipes/presets/{paper,cpu}.yaml`` hold the same numbers once the
section is wired into ``RecipeConfig`` (see docs/policy.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from motif_rl.config.train import TrainConfig

MOTIF_MODES = ("predicted", "none", "ground_truth")
INTEGRATORS = ("euler", "rk4")


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


@dataclass
class PolicyModelConfig:
    """DiT trunk and embodiment projectors. H_a comes from ``data.action_horizon``, d_e from the tokenizer."""

    hidden_size: int = 512  # D: width of every DiT token (paper: 512)
    num_layers: int = 16  # DiT blocks (paper: 16)
    num_heads: int = 8  # attention heads per block (paper: 8)
    mlp_ratio: float = 4.0  # MLP width = mlp_ratio * hidden_size inside a block
    dropout: float = 0.2  # dropout in attention and MLPs (paper: 0.2)
    state_tokens: int = 1  # tokens f_s makes from the proprioceptive state
    projector_hidden: int = 512  # hidden width of the per-robot state/action encoders and decoders
    time_frequency_dim: int = 256  # sinusoid features of the flow-time bucket before its MLP

    def __post_init__(self):
        for name in (
            "hidden_size",
            "num_layers",
            "num_heads",
            "state_tokens",
            "projector_hidden",
            "time_frequency_dim",
        ):
            _check(
                getattr(self, name) >= 1,
                f"policy.model.{name} must be >= 1, got {getattr(self, name)}",
            )
        _check(
            self.hidden_size % self.num_heads == 0,
            f"policy.model.hidden_size={self.hidden_size} must be divisible by num_heads={self.num_heads}",
        )
        _check(self.mlp_ratio > 0, f"policy.model.mlp_ratio must be > 0, got {self.mlp_ratio}")
        _check(
            0.0 <= self.dropout < 1.0, f"policy.model.dropout must be in [0, 1), got {self.dropout}"
        )


@dataclass
class FlowConfig:
    """Flow matching (paper §3.2, Table 7): tau = s * (1 - u), u ~ Beta(alpha, beta); x_0 noise, x_1 data."""

    beta_alpha: float = 1.5  # alpha of the Beta distribution of u (paper: 1.5)
    beta_beta: float = 1.0  # beta of the Beta distribution of u (paper: 1.0)
    noise_scale: float = 0.999  # s: tau never reaches 1 (pure data) during training (paper: 0.999)
    num_buckets: int = 1000  # flow-time buckets of the time embedding (paper: 1000)
    inference_steps: int = (
        4  # ODE integration steps from tau=0 (noise) to tau=1 (actions) (paper: 4)
    )
    integrator: str = "euler"  # "euler" (paper) or "rk4" (4 velocity calls per step)

    def __post_init__(self):
        _check(
            self.beta_alpha > 0 and self.beta_beta > 0,
            f"policy.flow.beta_alpha/beta_beta must be > 0, got {self.beta_alpha}, {self.beta_beta}",
        )
        _check(
            0.0 < self.noise_scale <= 1.0,
            f"policy.flow.noise_scale must be in (0, 1], got {self.noise_scale}",
        )
        _check(
            self.num_buckets >= 1, f"policy.flow.num_buckets must be >= 1, got {self.num_buckets}"
        )
        _check(
            self.inference_steps >= 1,
            f"policy.flow.inference_steps must be >= 1, got {self.inference_steps}",
        )
        _check(
            self.integrator in INTEGRATORS,
            f"policy.flow.integrator must be one of {INTEGRATORS}, got {self.integrator!r}",
        )


@dataclass
class ActorConfig:
    """How a chunk is executed in the env."""

    n_action_steps: int = (
        8  # actions executed from each chunk before re-planning (of H_a=16; paper DP setting)
    )
    noise_seed: int = 0  # seed of the fixed initial noise used under DETERMINISTIC exploration

    def __post_init__(self):
        _check(
            self.n_action_steps >= 1,
            f"policy.actor.n_action_steps must be >= 1, got {self.n_action_steps}",
        )


def _policy_train_defaults() -> TrainConfig:
    return TrainConfig(batch_size=64, epochs=60)


@dataclass
class PolicyStageConfig:
    """Stage III: the motif-conditioned flow-matching DiT policy."""

    motif: str = "predicted"  # "predicted" (Algorithm 1: frozen Stage II + codebook), "none" (w/o motif baseline), "ground_truth" (Stage I encoder on the future pose window: upper bound)
    model: PolicyModelConfig = field(default_factory=PolicyModelConfig)  # network sizes
    flow: FlowConfig = field(default_factory=FlowConfig)  # flow objective and integrator
    actor: ActorConfig = field(default_factory=ActorConfig)  # rollout-time chunk execution
    train: TrainConfig = field(
        default_factory=_policy_train_defaults
    )  # optimisation (batch 64, 60 epochs)

    def __post_init__(self):
        _check(
            self.motif in MOTIF_MODES,
            f"policy.motif must be one of {MOTIF_MODES}, got {self.motif!r}",
        )


def paper_policy_config() -> PolicyStageConfig:
    """Paper Table 7 (right) + Table 8 (Stage III)."""
    return PolicyStageConfig()


def cpu_policy_config() -> PolicyStageConfig:
    """Same structure at CPU size: 4 blocks of width 128 (see bench/policy_latency.py).

    dropout 0: at this size dropout's RNG took 170 of 650 ms of a batch-64 CPU step (measured
    step by step, see docs/policy.md); the Stage I cpu preset does the same.
    """
    return PolicyStageConfig(
        model=PolicyModelConfig(
            hidden_size=128,
            num_layers=4,
            num_heads=4,
            dropout=0.0,
            projector_hidden=128,
            time_frequency_dim=128,
        ),
        train=TrainConfig(batch_size=64, epochs=4, lr=1e-3, num_threads=1),
    )


PRESETS = {"paper": paper_policy_config, "cpu": cpu_policy_config}
