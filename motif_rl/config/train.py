"""The optimisation section every stage's training loop shares (paper Table 8).

Its own module (no motif-rl imports) so that stage configs can use it while the recipe
schema imports those stage configs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from motif_rl.config.validate import check as _check


@dataclass
class TrainConfig:
    """Optimisation and bookkeeping of one stage's training loop (paper Table 8)."""

    # windows per optimiser step
    batch_size: int = 128
    # passes over the training windows (one epoch = num_windows / batch_size steps)
    epochs: int = 20
    # stop after this many steps (0 = run all epochs); for smoke tests
    max_steps: int = 0
    # peak learning rate (AdamW)
    lr: float = 1e-4
    # AdamW weight decay
    weight_decay: float = 0.01
    # AdamW betas
    betas: list[float] = field(default_factory=lambda: [0.9, 0.999])
    # share of steps with linear warm-up, then cosine decay to 0
    warmup_ratio: float = 0.05
    # max global gradient norm (0 = no clipping)
    grad_clip: float = 1.0
    # steps between metric rows (TensorBoard + CSV)
    log_every: int = 10
    # steps between validation passes (0 = once per epoch)
    val_every: int = 0
    # batches per validation pass
    val_batches: int = 4
    # steps between checkpoints (0 = once per epoch); the last one is always written
    checkpoint_every: int = 0
    # how many step checkpoints to keep (the newest)
    keep_checkpoints: int = 2
    # torch CPU threads (0 = leave torch's default)
    num_threads: int = 0
    # bf16 autocast of the training forward on CUDA (ignored on CPU; no grad scaler needed for bf16)
    amp: bool = False
    # how often each (robot, task) pair is drawn: P(pair) ~ (its episodes)^pair_balance.
    # 1 = every episode equally likely (TorchRL's SliceSampler); 0 = every pair equally often;
    # in between tempers the Few pairs' share (at K = 5: 0.8 % of windows at 1, 2.3 % at 0.5)
    pair_balance: float = 1.0

    def __post_init__(self):
        _check(
            self.batch_size >= 2,
            f"train.batch_size must be >= 2 (InfoNCE needs pairs), got {self.batch_size}",
        )
        _check(
            0.0 <= self.pair_balance <= 1.0,
            f"train.pair_balance must be in [0, 1] (1 = uniform over episodes, 0 = uniform over "
            f"pairs), got {self.pair_balance}",
        )
        _check(self.epochs >= 1, f"train.epochs must be >= 1, got {self.epochs}")
        _check(self.max_steps >= 0, f"train.max_steps must be >= 0, got {self.max_steps}")
        _check(self.lr > 0, f"train.lr must be > 0, got {self.lr}")
        _check(self.weight_decay >= 0, f"train.weight_decay must be >= 0, got {self.weight_decay}")
        _check(
            len(self.betas) == 2 and all(0 <= b < 1 for b in self.betas),
            f"train.betas must be two numbers in [0, 1), got {self.betas}",
        )
        _check(
            0.0 <= self.warmup_ratio < 1.0,
            f"train.warmup_ratio must be in [0, 1), got {self.warmup_ratio}",
        )
        _check(self.grad_clip >= 0, f"train.grad_clip must be >= 0, got {self.grad_clip}")
        _check(self.log_every >= 1, f"train.log_every must be >= 1, got {self.log_every}")
        _check(
            self.val_every >= 0 and self.val_batches >= 1,
            "train.val_every must be >= 0 and train.val_batches >= 1",
        )
        _check(
            self.checkpoint_every >= 0,
            f"train.checkpoint_every must be >= 0, got {self.checkpoint_every}",
        )
        _check(
            self.keep_checkpoints >= 1,
            f"train.keep_checkpoints must be >= 1, got {self.keep_checkpoints}",
        )
        _check(self.num_threads >= 0, f"train.num_threads must be >= 0, got {self.num_threads}")
        _check(isinstance(self.amp, bool), f"train.amp must be true or false, got {self.amp!r}")
