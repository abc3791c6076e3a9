"""Overhead of the TorchRL wrapper over raw ManiSkill (state observations, CPU).

Runs the same number of random-action steps through (1) the raw ManiSkill env of a
pair, (2) the TorchRL ``ManiSkillWrapper`` stepped by hand (``step_and_maybe_reset``),
and (3) a torchrl ``Collector`` with a random policy, interleaving the three so that
machine noise hits them alike. Prints steps/s and the ratios wrapped/raw.

    .venv/bin/python bench/env_overhead.py [--steps 500] [--repeats 3]

Ends with ``RESULT env_overhead_ratio=<wrapped/raw>`` (target >= 0.90) and
``RESULT collector_overhead_ratio=<collector/raw>``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

PAIRS = [("panda", "PushCube"), ("xarm6", "PickCube"), ("widowxai", "StackCube")]


def raw_steps_per_s(env, steps: int) -> float:
    env.reset(seed=0)
    space = env.unwrapped.single_action_space
    low, high = torch.as_tensor(space.low), torch.as_tensor(space.high)
    t0 = time.perf_counter()
    for _ in range(steps):
        action = (low + torch.rand_like(low) * (high - low))[None]
        _, _, terminated, truncated, _ = env.step(action)
        if bool(terminated.any() or truncated.any()):
            env.reset()
    return steps / (time.perf_counter() - t0)


def wrapped_steps_per_s(env, steps: int) -> float:
    env.set_seed(0)
    td = env.reset()
    t0 = time.perf_counter()
    for _ in range(steps):
        td.set("action", env.action_spec.rand())  # a random policy
        _, td = env.step_and_maybe_reset(td)
    return steps / (time.perf_counter() - t0)


def collector_steps_per_s(make, steps: int) -> float:
    from torchrl.collectors import Collector

    env = make()
    collector = Collector(env, policy=None, frames_per_batch=200, total_frames=steps)
    t0 = time.perf_counter()
    frames = 0
    for batch in collector:
        frames += batch.numel()
    rate = frames / (time.perf_counter() - t0)
    collector.shutdown()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)

    from motif_rl.envs import make_env, make_maniskill_env

    wrapped_ratios, collector_ratios = [], []
    for robot, task in PAIRS:
        raw_env = make_maniskill_env(robot, task)
        env = make_env(robot, task)
        raw, wrapped, coll = [], [], []
        for _ in range(args.repeats):
            raw.append(raw_steps_per_s(raw_env, args.steps))
            wrapped.append(wrapped_steps_per_s(env, args.steps))
            coll.append(
                collector_steps_per_s(lambda r=robot, t=task: make_env(r, t, seed=0), args.steps)
            )
        raw_env.close()
        env.close()
        r, w, c = (statistics.median(x) for x in (raw, wrapped, coll))
        wrapped_ratios.append(w / r)
        collector_ratios.append(c / r)
        print(
            f"{robot}/{task:<12} raw {r:7.1f} steps/s | wrapped {w:7.1f} ({w / r:.2f}x) | "
            f"collector {c:7.1f} ({c / r:.2f}x)"
        )
    print(f"RESULT env_overhead_ratio={statistics.mean(wrapped_ratios):.3f}")
    print(f"RESULT collector_overhead_ratio={statistics.mean(collector_ratios):.3f}")


if __name__ == "__main__":
    main()
