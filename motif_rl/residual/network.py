"""``ResidualMLP``: the deterministic residual policy as a plain ``nn.Module`` (no SB3 inside).

    obs (B, D) --body: [Linear, act] x L--> (B, H) --head: Linear--> (B, A)
               --squash--> residual (B, A) in [-1, 1]

The layers mirror SB3's deterministic actors: SAC's ``tanh(mu(latent_pi(obs)))`` and PPO's
``clip(action_net(policy_net(obs)), -1, 1)``. Training copies them out of the SB3 model
(``motif_rl.rl.export``), so the refined policy loads from safetensors without SB3 or pickle.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import nn

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}
SQUASHES = ("tanh", "clip")


@dataclass(frozen=True)
class ResidualNetConfig:
    """Shape of the residual network (stored in the checkpoint's config.json)."""

    # Flat observation size D.
    obs_dim: int
    # Residual size A (the robot's action dim).
    action_dim: int
    # Hidden layer sizes.
    hidden: list[int] = field(default_factory=lambda: [256, 256])
    # Hidden activation: "relu" (SB3 SAC's default) or "tanh" (SB3 PPO's).
    activation: str = "relu"
    # Output squashing: "tanh" (SAC) or "clip" to [-1, 1] (PPO).
    squash: str = "tanh"

    def __post_init__(self):
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"unknown activation {self.activation!r}; choose one of {', '.join(ACTIVATIONS)}"
            )
        if self.squash not in SQUASHES:
            raise ValueError(f"unknown squash {self.squash!r}; choose one of {', '.join(SQUASHES)}")

    def to_dict(self) -> dict:
        return asdict(self)


class ResidualMLP(nn.Module):
    """obs (B, D) -> residual (B, A) in [-1, 1]."""

    def __init__(self, cfg: ResidualNetConfig):
        super().__init__()
        self.cfg = cfg
        layers, width = [], cfg.obs_dim
        for h in cfg.hidden:
            layers += [nn.Linear(width, h), ACTIVATIONS[cfg.activation]()]
            width = h
        self.body = nn.Sequential(*layers)
        self.head = nn.Linear(width, cfg.action_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        out = self.head(self.body(obs))
        return torch.tanh(out) if self.cfg.squash == "tanh" else out.clamp(-1, 1)
