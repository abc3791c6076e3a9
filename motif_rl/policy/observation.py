"""The policy's own view of the scene (``policy.model.context = state | both``).

    TASK_STATE (B, E, 7), TASK_STATE_MASK (B, E), TCP_POSE (B, 7)   base frame, metres
      -> positions standardised with the training split's mean / std (set once before training)
      -> TaskStateEncoder (MLP per entity + slot embedding, the TCP pose as one more token;
         orientations as sign-canonical quaternions or rot6d: policy.model.state_rotation)
      -> tokens (B, E + 1, D_c), mask (B, E + 1)

    context = "state": the DiT cross-attends to these tokens only;
    context = "both" : to [frozen Stage II context tokens, these tokens].

Unlike Stage II's context encoder, frozen after its motif regression, this encoder is trained
by the flow loss itself, like the projections the paper trains after its frozen DINOv2/T5
backbones. It sees object poses (privileged state), never joint values.
"""

from __future__ import annotations

import torch
from torch import nn

from motif_rl.encoders.state import TaskStateEncoder


class ObservationTokens(nn.Module):
    """``forward(task_state, task_state_mask, tcp_pose) -> (tokens (B, E+1, D), mask (B, E+1))``."""

    def __init__(self, out_dim: int, hidden_dim: int, num_entities: int, rotation: str = "quat"):
        super().__init__()
        self.encoder = TaskStateEncoder(
            out_dim, hidden_dim, num_entities, include_tcp=True, rotation=rotation
        )
        self.register_buffer("position_mean", torch.zeros(3))
        self.register_buffer("position_std", torch.ones(3))

    @torch.no_grad()
    def set_normalization(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        """Position mean / std (3,) over the training split's real entities and TCP poses."""
        self.position_mean.copy_(mean)
        self.position_std.copy_(std.clamp_min(1e-3))

    def _standardise(self, poses: torch.Tensor) -> torch.Tensor:
        pos = (poses[..., :3] - self.position_mean) / self.position_std
        return torch.cat([pos, poses[..., 3:]], dim=-1)

    def forward(self, task_state, task_state_mask, tcp_pose):
        return self.encoder(
            self._standardise(task_state.float()),
            task_state_mask,
            self._standardise(tcp_pose.float()),
        )


@torch.no_grad()
def position_statistics(
    source, generator: torch.Generator, batches: int = 8, batch_size: int = 256
) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and std (3,) of the positions of real task-state entities and the TCP in ``source``'s
    windows (drawn with their own ``generator``: the training stream stays put)."""
    from motif_rl import keys

    rows = []
    for _ in range(batches):
        batch = source.sample(batch_size, generator)
        state, mask = batch.get(keys.TASK_STATE), batch.get(keys.TASK_STATE_MASK).bool()
        rows += [state[..., :3][mask], batch.get(keys.TCP_POSE)[..., :3].reshape(-1, 3)]
    x = torch.cat(rows).double()
    return x.mean(0).float(), x.std(0).float()
