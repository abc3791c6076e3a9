"""``RecipeConfig``: a whole run, one section per stage (LeRobot style: a comment on every field,
checks in ``__post_init__``).

    RecipeConfig
    ├── name, seed, device
    ├── data:       DataConfig             dataset, allocation table + K, H_s, H_a, KTC
    ├── tokenizer:  TokenizerStageConfig   Stage I   (config/tokenizer.py)
    ├── predictor:  PredictorStageConfig   Stage II  (config/predictor.py)
    ├── policy:     PolicyStageConfig      Stage III (config/policy.py)
    └── run:        RunConfig              demos + evaluation around the stages (config/run.py)

The DP baseline's ``baseline_dp:`` section (config/diffusion_policy.py) is read next to it by
``config.loader``. Field comments are the help text; ``valid_keys(RecipeConfig)`` lists every
dotted key.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from motif_rl.config.data import DataConfig
from motif_rl.config.policy import PolicyStageConfig
from motif_rl.config.predictor import PredictorStageConfig
from motif_rl.config.run import RunConfig
from motif_rl.config.tokenizer import TokenizerStageConfig, conv_output_length
from motif_rl.config.validate import check as _check


@dataclass
class RecipeConfig:
    """A whole run: data + one section per stage."""

    # recipe name (recorded in checkpoints and run folders)
    name: str = "custom"
    # seeds torch, numpy, python and the window sampler
    seed: int = 0
    # "cpu", "cuda", "cuda:N" or "auto" (cuda when available)
    device: str = "auto"
    # dataset and windows
    data: DataConfig = field(default_factory=DataConfig)
    # Stage I
    tokenizer: TokenizerStageConfig = field(default_factory=TokenizerStageConfig)
    # Stage II
    predictor: PredictorStageConfig = field(default_factory=PredictorStageConfig)
    # Stage III
    policy: PolicyStageConfig = field(default_factory=PolicyStageConfig)
    # demos + evaluation around the stages (motif-rl run)
    run: RunConfig = field(default_factory=RunConfig)

    def __post_init__(self):
        _check(
            self.device == "auto" or self.device == "cpu" or self.device.startswith("cuda"),
            f"device must be 'auto', 'cpu' or 'cuda[:N]', got {self.device!r}",
        )
        _check(self.seed >= 0, f"seed must be >= 0, got {self.seed}")
        m = self.tokenizer.model
        length = conv_output_length(self.data.window_size, m.conv_kernels, m.conv_strides)
        _check(
            length == m.num_tokens,
            f"tokenizer.model.num_tokens={m.num_tokens} but the conv stack (kernels "
            f"{m.conv_kernels}, strides {m.conv_strides}) turns "
            f"data.window_size={self.data.window_size} steps into {length} tokens: change "
            "num_tokens, the window size or the strides so they agree",
        )
        by_robot = self.policy.actor.n_action_steps_by_robot
        for robot, steps in {"": self.policy.actor.n_action_steps, **by_robot}.items():
            key = f"n_action_steps_by_robot.{robot}" if robot else "n_action_steps"
            _check(
                steps <= self.data.action_horizon,
                f"policy.actor.{key}={steps} exceeds the chunk length data.action_horizon="
                f"{self.data.action_horizon}: it must be in [1, {self.data.action_horizon}]",
            )
