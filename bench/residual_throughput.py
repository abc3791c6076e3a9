"""Throughput of the residual RL loop (``motif-rl residual``) against the plain env, CPU.

Four rates on one pair (panda/PushCube, state observations), interleaved so that machine
noise hits them alike:

    plain      the TorchRL-wrapped ManiSkill env, random actions (what any RL loop pays)
    hold       ``ResidualEnv`` around the ``hold`` base: the residual MDP's own cost
    motif      ``ResidualEnv`` around a cpu-preset MOTIF actor (random weights: the cost is the
               architecture's, not the weights'), r = 0
    sac        the whole SB3 SAC loop on ``motif`` (one gradient step of batch 256 per env step,
               the ``ResidualConfig`` defaults), after its learning-starts phase
    noise      ``NoiseEnv`` (``action_space=noise``) around the same actor with steered noise:
               one step per chunk, counted here in env steps

    .venv/bin/python bench/residual_throughput.py [--steps 600] [--repeats 3] [--policy DIR]

``--policy DIR`` times a trained policy checkpoint instead of the random-weight actor (it must
act for panda). Ends with ``RESULT residual_env_steps_per_s``, ``RESULT plain_env_steps_per_s``,
``RESULT residual_env_ratio`` (motif / plain), ``RESULT base_actor_step_fraction`` (the base
actor's share of a residual env step: (t_motif - t_hold) / t_motif),
``RESULT sac_loop_steps_per_s``, ``RESULT sac_update_step_fraction`` (the gradient step's
share of a training step), ``RESULT noise_env_steps_per_s`` and ``RESULT noise_env_ratio``
(noise / plain; with ``--policy``: that checkpoint, steered).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROBOT, TASK = "panda", "PushCube"


def plain_rate(env, steps: int) -> float:
    td = env.reset()
    t0 = time.perf_counter()
    for _ in range(steps):
        td.set("action", env.action_spec.rand())
        _, td = env.step_and_maybe_reset(td)
    return steps / (time.perf_counter() - t0)


def residual_rate(env, steps: int) -> float:
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(zero)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def noise_rate(env, steps: int) -> float:
    """Env steps per second of the chunk-level noise env (zero noise), at least ``steps``."""
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    done_steps, t0 = 0, time.perf_counter()
    while done_steps < steps:
        _, _, terminated, truncated, info = env.step(zero)
        done_steps += info["env_steps"]
        if terminated or truncated:
            env.reset()
    return done_steps / (time.perf_counter() - t0)


def sac_rate(model, steps: int) -> float:
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False, progress_bar=False)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--policy", default=None, help="a trained policy checkpoint (panda)")
    args = parser.parse_args()
    torch.set_num_threads(1)

    from stable_baselines3.common.vec_env import DummyVecEnv

    from motif_rl.config.residual import ResidualConfig
    from motif_rl.envs import make_env
    from motif_rl.quiet import quiet_third_party
    from motif_rl.rl.algorithms import make_model
    from motif_rl.rl.env import ResidualEnv
    from motif_rl.rl.noise_env import NoiseEnv

    quiet_third_party()
    if args.policy:
        motif = ResidualEnv(ROBOT, TASK, args.policy)
        steered = {"policy.actor.chunk_noise": "steered"}
        noise = NoiseEnv(ROBOT, TASK, args.policy, base_test_time=steered)
        label = args.policy
    else:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from policy_latency import motif_actor

        motif = ResidualEnv(ROBOT, TASK, actor=motif_actor("cpu")[0])
        noise = NoiseEnv(ROBOT, TASK, actor=motif_actor("cpu", chunk_noise="steered")[0])
        label = "cpu-preset MOTIF actor, random weights"
    plain, hold = make_env(ROBOT, TASK, seed=0), ResidualEnv(ROBOT, TASK, "hold")

    cfg = ResidualConfig(robot=ROBOT, task=TASK, progress_bar=False)
    cfg.sac.learning_starts = 0
    model = make_model(cfg, DummyVecEnv([lambda: motif]), tensorboard_log=None)
    model.learn(total_timesteps=cfg.sac.batch_size, progress_bar=False)  # fill a first batch

    rates: dict[str, list[float]] = {"plain": [], "hold": [], "motif": [], "sac": [], "noise": []}
    for _ in range(args.repeats):
        rates["plain"].append(plain_rate(plain, args.steps))
        rates["hold"].append(residual_rate(hold, args.steps))
        rates["motif"].append(residual_rate(motif, args.steps))
        rates["sac"].append(sac_rate(model, args.steps))
        rates["noise"].append(noise_rate(noise, args.steps))
    med = {k: statistics.median(v) for k, v in rates.items()}

    print(f"pair {ROBOT}/{TASK}, base: {label}; {args.steps} steps x {args.repeats} repeats")
    print(f"{'loop':<8}{'steps/s (median)':>18}{'min':>10}{'max':>10}")
    for k, v in rates.items():
        print(f"{k:<8}{med[k]:>18.1f}{min(v):>10.1f}{max(v):>10.1f}")
    t_hold, t_motif, t_sac = 1 / med["hold"], 1 / med["motif"], 1 / med["sac"]
    print(f"RESULT residual_env_steps_per_s={med['motif']:.1f}")
    print(f"RESULT plain_env_steps_per_s={med['plain']:.1f}")
    print(f"RESULT residual_env_ratio={med['motif'] / med['plain']:.3f}")
    print(f"RESULT base_actor_step_fraction={max(t_motif - t_hold, 0.0) / t_motif:.3f}")
    print(f"RESULT sac_loop_steps_per_s={med['sac']:.1f}")
    print(f"RESULT sac_update_step_fraction={max(t_sac - t_motif, 0.0) / t_sac:.3f}")
    print(f"RESULT noise_env_steps_per_s={med['noise']:.1f}")
    print(f"RESULT noise_env_ratio={med['noise'] / med['plain']:.3f}")


if __name__ == "__main__":
    main()
