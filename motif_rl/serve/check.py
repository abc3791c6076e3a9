"""``motif-rl serve --check``: one simulated episode driven through a real server and client.

    server (background thread, 127.0.0.1, a free port) <-- PolicyClient --> make_env(robot, task)
    every n_action_steps env steps: observation -> client.act -> chunk (T, A); execute
    chunk[:n_action_steps]; the episode runs to the time limit (as ``motif-rl eval``'s do)

Reports success (``success_once``, the paper's criterion, and ``success_at_end``) and the
round-trip latency of each chunk. The task defaults to the first one the policy was trained on
for the robot. A data-only robot has no simulator: the check then sends a few well-formed
observations of zeros (the server's whole path) and says that no episode could run.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field

import numpy as np

from motif_rl import keys
from motif_rl.serve.client import PolicyClient
from motif_rl.serve.observation import IMAGE_KEYS, INSTRUCTION, ROBOT, example_observation
from motif_rl.serve.policy import ServedPolicy
from motif_rl.serve.server import PolicyServer


@dataclass
class CheckResult:
    robot: str
    task: str | None  # None: no simulator (data-only robot)
    steps: int = 0
    success_once: bool | None = None
    success_at_end: bool | None = None
    latencies_ms: list[float] = field(default_factory=list)  # one per chunk, round trip

    def summary(self) -> str:
        lat = self.latencies_ms
        timing = (
            f"latency per chunk (loopback round trip, {len(lat)} chunks): median "
            f"{statistics.median(lat):.1f} ms, max {max(lat):.1f} ms"
            if lat
            else "no chunks"
        )
        if self.task is None:
            return (
                f"[serve --check] {self.robot} is a data-only robot (no ManiSkill agent): no "
                f"simulator to run an episode in. The server answered {len(lat)} observations "
                f"of zeros with chunks; {timing}. Check the policy on the real robot"
            )
        return (
            f"[serve --check] {self.robot}/{self.task}: success_once={self.success_once} "
            f"success_at_end={self.success_at_end} ({self.steps} steps); {timing}"
        )


def default_task(policy_spec: str, robot: str) -> str:
    """The first task the policy was trained on for ``robot`` (else the first task)."""
    from motif_rl.envs.spec import list_tasks
    from motif_rl.eval.policies import policy_allocation

    allocation = policy_allocation(policy_spec) or {}
    trained = [t for t, kind in (allocation.get(robot) or {}).items() if kind != "none"]
    return trained[0] if trained else list_tasks()[0]


def env_observation(td, policy: ServedPolicy, instruction: str | None) -> dict:
    """The wire observation of a batch-1 env TensorDict (what a robot client would send)."""
    obs: dict = {ROBOT: policy.robot}
    for key in policy.fields:
        if key == keys.INSTRUCTION_ID and instruction is not None:
            obs[INSTRUCTION] = instruction
            continue
        obs[key] = td.get(key)[0].cpu().numpy()
    return obs


def _timed_act(client: PolicyClient, obs: dict, out: list[float]) -> np.ndarray:
    t0 = time.perf_counter()
    chunk = client.act(obs)
    out.append((time.perf_counter() - t0) * 1e3)
    return chunk


def run_check(
    policy: ServedPolicy,
    task: str,
    *,
    seed: int = 0,
    timeout_s: float = 60.0,
    synthetic_requests: int = 5,
) -> CheckResult:
    """One episode of ``policy.robot`` in ``task`` through a loopback server (see module doc)."""
    import torch

    from motif_rl.embodiment import get_embodiment
    from motif_rl.embodiment.data_only import is_data_only
    from motif_rl.seeds import eval_seed

    result = CheckResult(policy.robot, task)
    server = PolicyServer(policy, "127.0.0.1", 0, log=lambda msg: None)
    with server, PolicyClient(server.address, timeout_s=timeout_s) as client:
        info = client.info()
        if is_data_only(get_embodiment(policy.robot)):
            result.task = None
            obs = example_observation(policy.robot, policy.fields)
            for _ in range(synthetic_requests):
                _timed_act(client, obs, result.latencies_ms)
            return result
        from motif_rl.envs import make_env

        obs_mode = "rgb" if any(k in policy.fields for k in IMAGE_KEYS) else "state"
        env = make_env(
            policy.robot,
            task,
            obs=obs_mode,
            ignore_terminations=True,
            episode_seeds=[eval_seed(seed, 0)],
        )
        try:
            instruction = env.pair_spec.instruction
            k = int(info["n_action_steps"])
            td = env.reset()
            chunk = None
            for step in range(env.pair_spec.max_episode_steps):
                if step % k == 0:
                    chunk = _timed_act(
                        client, env_observation(td, policy, instruction), result.latencies_ms
                    )
                td.set(keys.ACTION, torch.as_tensor(chunk[step % k])[None])
                stepped, td = env.step_and_maybe_reset(td)
                nxt = stepped.get("next")
                result.success_once = bool(nxt.get(keys.SUCCESS_ONCE).any())
                result.success_at_end = bool(nxt.get(keys.SUCCESS).any())
                result.steps = step + 1
        finally:
            env.close()
    return result
