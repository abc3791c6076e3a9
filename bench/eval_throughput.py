"""Throughput of the evaluation path (torchrl Collector + actor) vs the raw ManiSkill env.

    .venv/bin/python bench/eval_throughput.py [--policy random|CKPT] [--robot panda]
        [--task PushCube] [--episodes 3]

Runs the same number of steps through raw ManiSkill with random actions and through
``motif_rl.eval.runner.rollout_pair`` (a Collector with the policy, episodes run to the
time limit, env creation included), in one process after a warm-up episode. Ends with
``RESULT eval_overhead_ratio=<eval/raw steps/s>`` and ``RESULT eval_steps_per_s=<x>``.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="random")
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--task", default="PushCube")
    parser.add_argument("--episodes", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)

    from motif_rl.envs import make_maniskill_env
    from motif_rl.envs.spec import load_pair_spec
    from motif_rl.eval.runner import EvalRequest, rollout_pair

    steps = load_pair_spec(args.robot, args.task).max_episode_steps * args.episodes
    raw = make_maniskill_env(args.robot, args.task)
    raw.reset(seed=0)
    space = raw.unwrapped.single_action_space
    low, high = torch.as_tensor(space.low), torch.as_tensor(space.high)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = raw.step((low + torch.rand_like(low) * (high - low))[None])
        if bool(trunc.any()):
            raw.reset()
    raw_rate = steps / (time.perf_counter() - t0)
    raw.close()

    with tempfile.TemporaryDirectory() as out:
        # Warm-up: imports and torch's lazy set-up happen once per worker process, not per step.
        rollout_pair(
            EvalRequest(policy=args.policy, pairs=[(args.robot, args.task)], out=out, episodes=1),
            args.robot,
            args.task,
        )
        request = EvalRequest(
            policy=args.policy, pairs=[(args.robot, args.task)], out=out, episodes=args.episodes
        )
        t0 = time.perf_counter()
        records = rollout_pair(request, args.robot, args.task)
        eval_rate = sum(r.length for r in records) / (time.perf_counter() - t0)
    print(
        f"[bench] {args.robot}/{args.task}, policy={args.policy}: "
        f"raw {raw_rate:.1f} steps/s, eval path {eval_rate:.1f} steps/s"
    )
    print(f"RESULT eval_steps_per_s={eval_rate:.1f}")
    print(f"RESULT eval_overhead_ratio={eval_rate / raw_rate:.3f}")


if __name__ == "__main__":
    main()
