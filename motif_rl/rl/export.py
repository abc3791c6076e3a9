"""``residual_from_sb3``: the deterministic actor of a trained SB3 SAC/PPO model as a ResidualMLP.

    SAC: tanh(mu(latent_pi(obs)))                -> ResidualMLP(activation, squash="tanh")
    PPO: clip(action_net(policy_net(obs)), -1, 1) -> ResidualMLP(activation, squash="clip")

The copy holds the weights on the CPU and needs neither SB3 nor pickle to load.
"""

from __future__ import annotations

from torch import nn

from motif_rl.residual.network import ACTIVATIONS, ResidualMLP, ResidualNetConfig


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
