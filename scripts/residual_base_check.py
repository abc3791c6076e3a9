"""The base policy inside the residual training env, with a zero residual: does it act as in
``motif-rl eval``, and how often does it succeed on training-range seeds?

    python scripts/residual_base_check.py --policy CKPT --robot xarm6 --task LiftPegUpright \
        --episodes 12 [--seeds eval|train] [--eval-dir RUN/eval_before] [policy.KEY=VALUE ...]

``--seeds eval``: the evaluation seeds (``motif_rl.seeds.eval_seed(0, i)``); with ``--eval-dir``
(a ``motif-rl eval`` output of the same policy, pair and settings) each episode's success_once
is compared with the evaluation's, and a mismatch is an error. ``--seeds train``: seeds below
``EVAL_SEED_OFFSET`` as the training env draws them (fixed here, so the check repeats). The gap
between this rate and the training episodes' (``scripts/residual_curve.py``) is what the
residual's exploration costs the base.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from motif_rl.eval.policies import resolve_test_time  # noqa: E402
from motif_rl.rl.env import ResidualEnv  # noqa: E402
from motif_rl.seeds import EVAL_SEED_OFFSET, eval_seed  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", required=True)
    ap.add_argument("--robot", required=True)
    ap.add_argument("--task", required=True)
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--seeds", choices=("eval", "train"), default="eval")
    ap.add_argument("--eval-dir", help="a motif-rl eval dir to compare episode by episode")
    ap.add_argument("settings", nargs="*", help="the base's test-time settings (KEY=VALUE)")
    args = ap.parse_args()

    settings = resolve_test_time(args.policy, args.settings)
    if args.seeds == "eval":
        seeds = [eval_seed(0, i) for i in range(args.episodes)]
    else:
        rng = np.random.default_rng(12345)
        seeds = [int(s) for s in rng.integers(0, EVAL_SEED_OFFSET, args.episodes)]
    expected = {}
    if args.eval_dir:
        pair = Path(args.eval_dir, "pairs", f"{args.robot}__{args.task}.json")
        expected = {e["seed"]: e["success_once"] for e in json.loads(pair.read_text())["episodes"]}
    env = ResidualEnv(args.robot, args.task, args.policy, base_test_time=settings)
    zero = np.zeros(env.action_space.shape, np.float32)
    wins = 0
    try:
        for seed in seeds:
            env.reset(options={"episode_seed": seed})
            once, done = False, False
            while not done:
                _, _, terminated, truncated, info = env.step(zero)
                once, done = once or info["success_once"], terminated or truncated
            wins += once
            want = expected.get(seed)
            note = "" if want is None else f" (eval: {want})"
            print(f"seed {seed}: success_once {once}{note}")
            if want is not None and want != once:
                raise SystemExit(f"seed {seed}: the residual env's base differs from the eval")
    finally:
        env.close()
    print(f"RESULT base_success_once={100.0 * wins / len(seeds):.1f} episodes={len(seeds)}")


if __name__ == "__main__":
    main()
