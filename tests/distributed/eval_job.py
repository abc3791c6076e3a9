"""A torchrun job for tests/distributed/test_distributed_eval.py (not collected by pytest).

    PYTHONPATH=tests/distributed python -m torch.distributed.run --standalone --nproc-per-node 2 \
        tests/distributed/eval_job.py OUT ENV_FACTORY robot:Task,robot:Task,...

Evaluates the random policy on the pairs (1 episode each) with ``run_distributed_evaluation``.
"""

from __future__ import annotations

import json
import os
import sys


def raising_with_rank(robot, task, **kwargs):
    """An env factory that fails at once, naming the torchrun rank whose worker ran the pair."""
    raise RuntimeError(f"evaluated by rank {os.environ['RANK']}")


def main(out: str, env_factory: str, pairs: str) -> int:
    from motif_rl.eval.distributed import run_distributed_evaluation
    from motif_rl.eval.results import ResultsError
    from motif_rl.eval.runner import EvalRequest

    request = EvalRequest(
        policy="random",
        pairs=[tuple(p.split(":")) for p in pairs.split(",")],
        out=out,
        episodes=1,
        workers=1,
        env_factory=env_factory,
    )
    try:
        results = run_distributed_evaluation(request, progress=False)
    except ResultsError as err:  # rank 0, when no pair finished
        print(f"RANK0 ResultsError: {err}")
        return 0
    if results is not None:
        print("RANK0 RESULTS " + json.dumps(sorted(results["pairs"])))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
