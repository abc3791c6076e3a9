"""The policy a server holds: one observation in, one action chunk (T, A) out.

    wire observation --check_observation--> arrays --batch of 1--> TensorDict (1,)
        --the actor's chunk module (no MultiStepActorWrapper)--> POLICY_ACTION_CHUNK (1, T, A)
        -> (T, A) float32 numpy, of which the robot executes the first ``n_action_steps``

Served: Stage III policies (``policy``) and the Diffusion Policy baseline (``diffusion_policy``),
whose chunk chain is stateless, and ``hold`` (T = 1). A chunk is planned exactly as
``motif-rl eval`` plans it (``ExplorationType.DETERMINISTIC``: the fixed initial noise). Not
served: ``residual`` (its correction needs the base actor's state between steps) and
``gt_motif_oracle`` (it replays the simulator's expert).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase

from motif_rl import keys
from motif_rl.serve.observation import Field, check_observation, observation_fields

SERVABLE_STAGES = ("policy", "diffusion_policy")


class NotServableError(ValueError):
    """A policy that cannot be served (the message says what to serve instead)."""


@dataclass
class ServedPolicy:
    """A chunk module for one robot and what a client needs to know about it."""

    robot: str
    # TensorDict (1,) of the fields + ROBOT_ID -> ``out_key`` (1, T, A) (or (1, A) when T = 1)
    module: TensorDictModuleBase
    out_key: str
    chunk_size: int  # T
    action_dim: int  # A
    n_action_steps: int  # actions to execute per chunk before asking again
    fields: dict[str, Field]
    source: dict = field(default_factory=dict)  # {"policy": path or name, "stage": ...}

    def info(self) -> dict:
        """What ``PolicyClient.info()`` returns (JSON-able)."""
        return {
            "robot": self.robot,
            "chunk_size": self.chunk_size,
            "action_dim": self.action_dim,
            "n_action_steps": self.n_action_steps,
            "observation": {k: f.to_dict() for k, f in self.fields.items()},
            **self.source,
        }

    def check(self, obs) -> dict[str, np.ndarray]:
        return check_observation(obs, self.robot, self.fields)

    def to_tensordict(self, arrays: dict[str, np.ndarray]) -> TensorDict:
        from motif_rl.embodiment import robot_index

        data = {k: torch.from_numpy(np.ascontiguousarray(v))[None] for k, v in arrays.items()}
        data[keys.ROBOT_ID] = torch.full((1,), robot_index(self.robot), dtype=torch.int64)
        return TensorDict(data, batch_size=[1])

    @torch.inference_mode()
    def act_tensordict(self, td: TensorDict) -> np.ndarray:
        """(T, A) float32 chunk for a batch-1 TensorDict (the in-process path, no checks)."""
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        with set_exploration_type(ExplorationType.DETERMINISTIC):
            out = self.module(td).get(self.out_key)
        return out.reshape(self.chunk_size, self.action_dim).float().numpy()

    def act(self, obs) -> np.ndarray:
        """Check one wire observation and plan its chunk (T, A)."""
        return self.act_tensordict(self.to_tensordict(self.check(obs)))


def serve_actor(actor: TensorDictModuleBase, robot: str, source: dict | None = None):
    """A :class:`ServedPolicy` of a loaded TorchRL actor: a ``ChunkedActor`` (its chunk chain) or
    a one-step module writing ACTION (``hold``)."""
    from motif_rl.embodiment import get_embodiment
    from motif_rl.policy.actor import ChunkedActor

    action_dim = get_embodiment(robot).action_dim
    if isinstance(actor, ChunkedActor):
        wrapper = actor.wrapper
        module, out_key = actor.actor, keys.POLICY_ACTION_CHUNK
        chunk = int(wrapper.n_steps)
        n_exec = int(wrapper.replan_interval or chunk)
    elif keys.ACTION in actor.out_keys and keys.IS_INIT not in actor.in_keys:
        module, out_key, chunk, n_exec = actor, keys.ACTION, 1, 1
    else:
        raise NotServableError(
            f"{type(actor).__name__} is not a chunked actor: serve a policy checkpoint (stages "
            f"{', '.join(SERVABLE_STAGES)}) or 'hold'"
        )
    try:
        fields = observation_fields(robot, list(module.in_keys))
    except ValueError as err:
        raise NotServableError(str(err)) from None
    return ServedPolicy(
        robot=robot,
        module=module.eval() if isinstance(module, torch.nn.Module) else module,
        out_key=out_key,
        chunk_size=chunk,
        action_dim=action_dim,
        n_action_steps=n_exec,
        fields=fields,
        source=dict(source or {}),
    )


def load_served_policy(spec: str, robot: str) -> ServedPolicy:
    """The policy of ``motif-rl serve --policy SPEC --robot ROBOT``: a checkpoint directory of a
    servable stage, or ``hold``."""
    from motif_rl.embodiment import get_embodiment
    from motif_rl.eval.policies import describe_policy, hold_policy, load_policy

    get_embodiment(robot)  # an unknown robot: KeyError naming the registered ones / plugins
    if spec == "hold":
        return serve_actor(hold_policy(robot), robot, {"policy": "hold", "stage": None})
    if spec == "random":
        raise NotServableError(
            "--policy random needs an env's action spec; serve 'hold' or a checkpoint"
        )
    described = describe_policy(spec)  # PolicyError for a path that is not a checkpoint
    stage = described.get("stage")
    if stage not in SERVABLE_STAGES:
        why = {
            "residual": "its residual correction depends on the base actor's state between "
            "steps; serve its base policy (recorded in its manifest) instead",
            "gt_motif_oracle": "it replays the simulator's expert for each seed; a robot has no "
            "such reference",
        }.get(stage, "it is not a policy")
        raise NotServableError(
            f"{Path(spec)}: a {stage!r} checkpoint cannot be served ({why}); serve a checkpoint "
            f"of stage {' or '.join(SERVABLE_STAGES)}"
        )
    t0 = time.perf_counter()
    actor = load_policy(spec, robot, None)
    served = serve_actor(actor, robot, described)
    served.source["load_s"] = round(time.perf_counter() - t0, 2)
    return served
