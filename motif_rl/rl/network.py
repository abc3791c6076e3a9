"""``ResidualMLP``: the deterministic residual policy as a plain ``nn.Module`` (no SB3 inside).

    obs (B, D) --body: [Linear, act] x L--> (B, H) --head: Linear--> (B, A) --squash--> residual (B, A) in [-1, 1]

SAC's deterministic action is ``tanh(mu(latent_pi(obs)))`` and PPO's is
``clip(action_net(policy_net(obs)), -1, 1)``; :func:`residual_from_sb3` copies those layers
out of a trained SB3 model, so the refined policy loads from safetensors without SB3 or pickle.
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


def _sb3_parts(model) -> tuple[nn.Sequential, nn.Linear, str, str]:
    """(body, head, activation, squash) of an SB3 SAC or PPO model's deterministic actor."""
    from stable_baselines3 import PPO, SAC

    if isinstance(model, SAC):
        actor = model.actor
        if actor.use_sde:
            raise ValueError("residual export does not support SAC with gSDE (use_sde=True)")
        return actor.latent_pi, actor.mu, _activation_name(actor.latent_pi), "tanh"
    if isinstance(model, PPO):
        policy = model.policy
        if policy.squash_output:
            raise ValueError("residual export expects PPO without squash_output (gSDE off)")
        return (
            policy.mlp_extractor.policy_net,
            policy.action_net,
            _activation_name(policy.mlp_extractor.policy_net),
            "clip",
        )
    raise TypeError(
        f"cannot export a residual from {type(model).__name__}; expected SB3 SAC or PPO"
    )


def _activation_name(body: nn.Sequential) -> str:
    for layer in body:
        for name, cls in ACTIVATIONS.items():
            if isinstance(layer, cls):
                return name
    return "relu"


def residual_from_sb3(model) -> ResidualMLP:
    """A ResidualMLP holding a copy of the SB3 model's deterministic actor (weights on CPU)."""
    body, head, activation, squash = _sb3_parts(model)
    linears = [m for m in body if isinstance(m, nn.Linear)]
    cfg = ResidualNetConfig(
        obs_dim=int(model.observation_space.shape[0]),
        action_dim=int(model.action_space.shape[0]),
        hidden=[m.out_features for m in linears],
        activation=activation,
        squash=squash,
    )
    net = ResidualMLP(cfg)
    net.body.load_state_dict({k: v.detach().cpu() for k, v in body.state_dict().items()})
    net.head.load_state_dict({k: v.detach().cpu() for k, v in head.state_dict().items()})
    return net.eval()
