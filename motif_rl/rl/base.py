"""The frozen base actor, stepped alongside the env: it proposes the action of every step.

It is any TorchRL actor ``load_policy`` gives (``hold``, a MOTIF checkpoint, ...). A chunking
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
    """The ``MultiStepActorWrapper`` inside ``actor`` (itself included), or None for a per-step actor."""
    for module in actor.modules():
        if isinstance(module, MultiStepActorWrapper):
            return module
    return None


class BaseActor:
    """A frozen TorchRL actor: ``propose(td) -> (action (B, A), phase (B, 1) | None)``, deterministic, no grad."""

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
        if self.chunker is None:
            return None
        return int(self.chunker.replan_interval or self.chunker.n_steps)

    def propose(self, td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Run the actor on ``td`` in place (it writes ACTION and its chunk state); return the action and phase."""
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            self.actor(td)
        action = td.get(keys.ACTION)
        if self.chunker is None:
            return action, None
        counter = td.get(self.chunker.counter_key).to(action.dtype).reshape(*td.batch_size, 1)
        return action, (counter - 1) / self.replan_interval
