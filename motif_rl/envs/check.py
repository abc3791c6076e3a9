"""``motif-rl envs check``: build, reset and step every requested pair; one row per pair."""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass

import torch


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
    """Make the pair's env, reset with ``seed``, take ``steps`` random actions."""
    from motif_rl import keys
    from motif_rl.envs import make_env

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
        f"{pair:<26} OK    action_dim={c.action_dim:<2} steps/s={c.steps_per_s:7.1f}  "
        f"obs={','.join(c.obs_keys)}"
    )
