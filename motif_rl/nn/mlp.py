"""Small MLPs: a thin front end on torchrl's ``MLP`` so every stage builds them the same way."""

from __future__ import annotations

from torch import nn
from torchrl.modules import MLP


def make_mlp(
    in_dim: int, out_dim: int, hidden_dim: int, depth: int = 1, dropout: float = 0.0
) -> nn.Module:
    """``in_dim -> [hidden_dim, GELU] x depth -> out_dim`` (acts on the last dim of any shape)."""
    if min(in_dim, out_dim, hidden_dim) < 1 or depth < 0:
        raise ValueError(
            f"bad MLP sizes: in={in_dim}, out={out_dim}, hidden={hidden_dim}, depth={depth}"
        )
    return MLP(
        in_features=in_dim,
        out_features=out_dim,
        depth=depth,
        num_cells=hidden_dim,
        activation_class=nn.GELU,
        dropout=dropout if dropout > 0 else None,
    )
