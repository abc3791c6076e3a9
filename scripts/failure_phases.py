"""Where a policy's episodes go wrong, from the state of its rollouts (no rendering needed).

    python scripts/failure_phases.py --policy CKPT_DIR --pairs panda:PickCube,xarm6:StackCube \
        --episodes 20 --out phases.json

Each evaluation episode (seeds ``motif_rl.seeds.eval_seed(seed, i)``, deterministic policy, run to
the time limit like ``motif-rl eval``) is put in the first phase it did not get past:

    never reached      the TCP never came within --reach m of the object (task-state entity 0)
    reached, no lift   reached, but the object never rose --lift m above its start
                       (tasks that pick the object up: PickCube, StackCube, PlaceSphere,
                       LiftPegUpright; pushing tasks skip this phase)
    lifted, failed     lifted (or, pushing: reached) but never successful
    success, lost      successful at some step but not at the episode's end
    success at end     successful at the end

Prints one table row per pair and writes the per-episode numbers (min TCP-object distance,
max lift, first success step) to --out.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

LIFT_TASKS = ("PickCube", "StackCube", "PlaceSphere", "LiftPegUpright")
PHASES = ("never reached", "reached, no lift", "lifted, failed", "success, lost", "success at end")


def episode_phase(td, task: str, reach: float, lift: float) -> dict:
    """The phase and the numbers behind it for one rollout TensorDict (T,)."""
    from motif_rl import keys

    nxt = td["next"]
    obj = nxt[keys.TASK_STATE][:, 0, :3]  # (T, 3) object position, base frame
    tcp = nxt[keys.TCP_POSE][:, :3]  # (T, 3)
    dist = (tcp - obj).norm(dim=-1)
    rise = obj[:, 2] - td[keys.TASK_STATE][0, 0, 2]
    success = nxt[keys.SUCCESS].reshape(-1).bool()
    reached = bool((dist < reach).any())
    lifted = bool((rise > lift).any()) if task in LIFT_TASKS else reached
    if success[-1]:
        phase = "success at end"
    elif success.any():
        phase = "success, lost"
    elif not reached:
        phase = "never reached"
    elif not lifted:
        phase = "reached, no lift"
    else:
        phase = "lifted, failed"
    first = int(success.nonzero()[0]) if success.any() else None
    return {
        "phase": phase,
        "min_tcp_object_m": round(float(dist.min()), 4),
        "max_lift_m": round(float(rise.max()), 4),
        "first_success_step": first,
        "length": int(td.shape[0]),
    }


def pair_phases(policy: str, robot: str, task: str, episodes: int, seed: int, reach, lift):
    from torchrl.envs import InitTracker, TransformedEnv
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from motif_rl.envs import make_env
    from motif_rl.eval.policies import load_policy
    from motif_rl.seeds import eval_seed

    seeds = [eval_seed(seed, i) for i in range(episodes)]
    env = TransformedEnv(
        make_env(robot, task, ignore_terminations=True, episode_seeds=seeds), InitTracker()
    )
    actor = load_policy(policy, robot, env)
    steps = env.pair_spec.max_episode_steps
    out = []
    for s in seeds:
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            td = env.rollout(steps, actor, break_when_any_done=False)
        out.append({"seed": s, **episode_phase(td[0], task, reach, lift)})
    env.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", required=True, help="a policy checkpoint dir (or random / hold)")
    ap.add_argument("--pairs", required=True, help="robot:Task,robot:Task,...")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="base evaluation seed (as motif-rl eval)")
    ap.add_argument("--reach", type=float, default=0.03, help="TCP-object distance (m)")
    ap.add_argument("--lift", type=float, default=0.02, help="object rise (m)")
    ap.add_argument("--out", default=None, help="JSON file for the per-episode numbers")
    args = ap.parse_args()
    torch.set_num_threads(1)
    report = {}
    print(f"| pair | episodes | {' | '.join(PHASES)} |")
    print(f"|---|---|{'---|' * len(PHASES)}")
    for word in args.pairs.split(","):
        robot, task = word.split(":")
        eps = pair_phases(args.policy, robot, task, args.episodes, args.seed, args.reach, args.lift)
        counts = {p: sum(e["phase"] == p for e in eps) for p in PHASES}
        report[f"{robot}/{task}"] = {"counts": counts, "episodes": eps}
        print(f"| {robot}/{task} | {len(eps)} | {' | '.join(str(counts[p]) for p in PHASES)} |")
    if args.out:
        from motif_rl.io import atomic_write_json

        atomic_write_json(Path(args.out), {"policy": args.policy, "pairs": report}, indent=1)


if __name__ == "__main__":
    main()
