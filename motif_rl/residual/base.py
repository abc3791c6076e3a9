"""The frozen base actor a residual refines: it proposes the action of every step.

It is any TorchRL actor (``hold``, a MOTIF or Diffusion Policy checkpoint's, ...). A chunking
actor (torchrl's ``MultiStepActorWrapper``, inside the MOTIF ``ChunkedActor``) keeps its
chunk queue and step counter in the TensorDict and re-plans when ``is_init`` is set, so the
caller steps the env with ``InitTracker`` and carries the TensorDict over with
``step_mdp(keep_other=True)``. The chunk phase of a step is ``(counter - 1) / replan_interval``
in [0, 1): 0 on the step a new chunk is planned.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules.tensordict_module.actors import MultiStepActorWrapper

from motif_rl import keys


def find_chunk_wrapper(actor: torch.nn.Module) -> MultiStepActorWrapper | None:
    """The ``MultiStepActorWrapper`` inside ``actor`` (itself included), or None for a
    per-step actor."""
    for module in actor.modules():
        if isinstance(module, MultiStepActorWrapper):
            return module
    return None


def replan_interval(chunker: MultiStepActorWrapper) -> int:
    """Env steps between two plans of a chunking actor."""
    return int(chunker.replan_interval or chunker.n_steps)


def chunk_phase(
    chunker: MultiStepActorWrapper, td: TensorDictBase, dtype: torch.dtype
) -> torch.Tensor:
    """(B, 1) chunk phase ``(counter - 1) / replan_interval`` of a (B,)-batched TensorDict the
    chunking actor has just acted on."""
    counter = td.get(chunker.counter_key).to(dtype).reshape(*td.batch_size, 1)
    return (counter - 1) / replan_interval(chunker)


class BaseActor:
    """A frozen TorchRL actor: ``propose(td) -> (action (B, A), phase (B, 1) | None)``,
    deterministic, no grad."""

    def __init__(self, actor: torch.nn.Module):
        self.actor = actor
        self.actor.eval()
        for p in self.actor.parameters():
            p.requires_grad_(False)
        self.chunker = find_chunk_wrapper(actor)

    @property
    def has_phase(self) -> bool:
        return self.chunker is not None

    @property
    def replan_interval(self) -> int | None:
        return None if self.chunker is None else replan_interval(self.chunker)

    def propose(self, td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Run the actor on ``td`` in place (it writes ACTION and its chunk state); return the
        action and phase."""
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            self.actor(td)
        action = td.get(keys.ACTION)
        if self.chunker is None:
            return action, None
        return action, chunk_phase(self.chunker, td, action.dtype)
