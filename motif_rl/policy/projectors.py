"""Embodiment-specific projectors (paper §4.3; GR00T's state/action encoders and action decoder).

Per registered robot r (proprio dim P_r, action dim A_r)::

    f_s^r : proprio (B_r, P_r)        -> state tokens  (B_r, S, D)
    f_a^r : x_tau   (B_r, H_a, A_r)   -> action tokens (B_r, H_a, D)      one MLP per chunk step
    g^r   : tokens  (B_r, H_a, D)     -> velocity      (B_r, H_a, A_r)

Batches may mix robots: inputs arrive zero-padded to P_max / A_max (PROPRIO_DIM_MASK,
ACTION_DIM_MASK); each sample goes through its own robot's projector (selected by
ROBOT_ID, the registry index) and outputs are zero-padded back to A_max. A new robot gets
fresh projectors (``add_robot``) while the shared trunk is reused.
"""

from __future__ import annotations

import torch
from torch import nn

from motif_rl.embodiment import get_embodiment, list_embodiments, robot_index
from motif_rl.nn.mlp import make_mlp


class UnknownRobotError(KeyError):
    """A sample's robot has no projector in this policy."""

    def __str__(self) -> str:  # KeyError quotes its message otherwise
        return str(self.args[0])


class EmbodimentProjectors(nn.Module):
    """State encoders, action encoders and action decoders, one set per robot name."""

    def __init__(
        self, robots: list[str], hidden_size: int, projector_hidden: int, state_tokens: int = 1
    ):
        super().__init__()
        if not robots:
            raise ValueError("a policy needs at least one robot")
        self.hidden_size, self.projector_hidden, self.state_tokens = (
            hidden_size,
            projector_hidden,
            state_tokens,
        )
        self.state_encoders = nn.ModuleDict()
        self.action_encoders = nn.ModuleDict()
        self.action_decoders = nn.ModuleDict()
        self._by_id: dict[int, str] = {}
        for name in robots:
            self.add_robot(name)

    @property
    def robots(self) -> list[str]:
        return list(self.state_encoders.keys())

    def add_robot(self, name: str) -> None:
        """Fresh projectors for robot ``name`` (from the embodiment registry)."""
        if name in self.state_encoders:
            raise ValueError(f"robot {name!r} already has projectors")
        spec = get_embodiment(name)
        D, H = self.hidden_size, self.projector_hidden
        self.state_encoders[name] = make_mlp(spec.proprio_dim, self.state_tokens * D, H, depth=1)
        self.action_encoders[name] = make_mlp(spec.action_dim, D, H, depth=1)
        self.action_decoders[name] = make_mlp(D, spec.action_dim, H, depth=1)
        self._by_id[robot_index(name)] = name

    def check_robots(self, robot_id: torch.Tensor) -> None:
        unknown = sorted({int(r) for r in robot_id.unique().tolist()} - set(self._by_id))
        if unknown:
            names = [
                list_embodiments()[r] if 0 <= r < len(list_embodiments()) else f"id {r}"
                for r in unknown
            ]
            raise UnknownRobotError(
                f"this policy has no projector for robot(s) {', '.join(names)}; it knows "
                f"{', '.join(self.robots)}. Train (or fine-tune) it with data of that robot so it "
                "gets its own projectors"
            )

    def _groups(self, robot_id: torch.Tensor):
        """(name, index tensor or None for 'whole batch') per robot present."""
        if robot_id.numel() == 1:  # batch 1 (a single env): no sort / unique
            yield self._by_id[int(robot_id.reshape(-1)[0])], None
            return
        ids = robot_id.unique().tolist()
        if len(ids) == 1:
            yield self._by_id[int(ids[0])], None
            return
        for r in ids:
            yield self._by_id[int(r)], (robot_id == r).nonzero(as_tuple=True)[0]

    def encode_state(self, proprio: torch.Tensor, robot_id: torch.Tensor) -> torch.Tensor:
        """(B, P_max) padded proprio -> (B, S, D)."""
        B = proprio.shape[0]
        out = proprio.new_zeros(B, self.state_tokens, self.hidden_size)
        for name, idx in self._groups(robot_id):
            p = get_embodiment(name).proprio_dim
            x = proprio[:, :p] if idx is None else proprio[idx, :p]
            y = self.state_encoders[name](x).view(-1, self.state_tokens, self.hidden_size)
            if idx is None:
                return y
            out[idx] = y
        return out

    def encode_actions(self, x_tau: torch.Tensor, robot_id: torch.Tensor) -> torch.Tensor:
        """(B, H_a, A_max) padded noised chunk -> (B, H_a, D)."""
        B, H, _ = x_tau.shape
        out = x_tau.new_zeros(B, H, self.hidden_size)
        for name, idx in self._groups(robot_id):
            a = get_embodiment(name).action_dim
            y = self.action_encoders[name](x_tau[..., :a] if idx is None else x_tau[idx, :, :a])
            if idx is None:
                return y
            out[idx] = y
        return out

    def decode_actions(
        self, tokens: torch.Tensor, robot_id: torch.Tensor, a_max: int
    ) -> torch.Tensor:
        """(B, H_a, D) trunk outputs -> (B, H_a, A_max) velocity, zero in padded dims."""
        B, H, _ = tokens.shape
        out = tokens.new_zeros(B, H, a_max)
        for name, idx in self._groups(robot_id):
            a = get_embodiment(name).action_dim
            if idx is None:
                out[..., :a] = self.action_decoders[name](tokens)
            else:
                out[idx, :, :a] = self.action_decoders[name](tokens[idx])
        return out
