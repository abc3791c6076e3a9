"""``motif-rl envs check``: build, reset and step every requested pair; one row per pair.

A row's OK says that the pair's env spec loads and its env builds, resets and steps with
random actions: nothing more (:data:`OK_MEANS`). Whether the robot is *usable* is what
``envs check --deep`` (the agent contract, motif_rl/experts/contract.py) and a 3-demo
``demos generate`` (do the experts solve the tasks?) tell.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass

import torch

# What an OK row means, and what to run before calling a new robot usable.
OK_MEANS = (
    "OK = the pair's env spec loads and its env builds, resets and steps with random actions; "
    "it does not mean experts can use the robot. For a new robot also run `motif-rl envs check "
    "--deep --robots NAME` (the agent contract) and `motif-rl demos generate --robots NAME "
    "--num 3 --out DIR` (do the experts solve its tasks?) (docs/embodiments.md)"
)


@dataclass
class PairCheck:
    robot: str
    task: str
    ok: bool
    action_dim: int = 0
    obs_keys: tuple[str, ...] = ()
    steps_per_s: float = 0.0
    error: str = ""


def check_pair(
    robot: str, task: str, obs: str = "state", steps: int = 50, seed: int = 0
) -> PairCheck:
    """Load the pair's env spec, make its env, reset with ``seed``, take ``steps`` random
    actions (an OK row means only that: :data:`OK_MEANS`)."""
    from motif_rl import keys
    from motif_rl.envs import make_env
    from motif_rl.envs.spec import load_pair_spec

    try:
        load_pair_spec(robot, task)
    except Exception as err:  # noqa: BLE001  (the spec files: name them, build nothing)
        return PairCheck(robot, task, False, error=f"env spec: {type(err).__name__}: {err}")
    env = None
    try:
        env = make_env(robot, task, obs=obs, seed=seed)
        td = env.reset()
        for k in (keys.SUCCESS, keys.SUCCESS_ONCE, keys.TCP_POSE, keys.TASK_STATE):
            if k not in td.keys():
                raise RuntimeError(f"reset output lacks {k!r}")
        t0 = time.perf_counter()
        for _ in range(steps):
            td = env.rand_step(td)
            td = td["next"] if not bool(td["next", "done"].any()) else env.reset()
        rate = steps / (time.perf_counter() - t0)
        if not torch.isfinite(td[keys.PROPRIO]).all():
            raise RuntimeError("non-finite proprioception after random steps")
        obs_keys = tuple(sorted(k for k in env.observation_spec.keys()))
        return PairCheck(robot, task, True, env.action_spec.shape[-1], obs_keys, rate)
    except Exception as err:  # a row per pair: report and carry on with the others
        msg = f"{type(err).__name__}: {err}"
        if not str(err):
            msg += "\n" + traceback.format_exc(limit=3)
        return PairCheck(robot, task, False, error=msg)
    finally:
        if env is not None:
            env.close()


def format_row(c: PairCheck) -> str:
    pair = f"{c.robot}/{c.task}"
    if not c.ok:
        return f"{pair:<26} FAIL  {c.error}"
    return (
        f"{pair:<26} OK    spec loads, env builds/resets/steps; action_dim={c.action_dim:<2} "
        f"steps/s={c.steps_per_s:7.1f}  obs={','.join(c.obs_keys)}"
    )
