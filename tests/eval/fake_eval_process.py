"""One ``run_evaluation`` process whose pair workers are replaced by an in-process fake that
behaves like them (sleep, then save the pair; a pair another run finished meanwhile becomes an
error file, as a real worker's FileExistsError does). Run as ``python fake_eval_process.py OUT``."""

import sys
import time

import motif_rl.eval.runner as runner
from motif_rl.eval.metrics import EpisodeOutcome
from motif_rl.eval.resume import save_pair, save_pair_error
from motif_rl.seeds import eval_seed

PAIRS = [("panda", "PushCube"), ("panda", "PickCube")]


def fake_evaluate_pairs(request, todo, allocation, progress=True, total=None):
    for robot, task in todo:
        time.sleep(0.5)
        outcomes = [
            EpisodeOutcome(robot, task, eval_seed(0, i), i == 0, i == 0, 30, 1.0) for i in range(2)
        ]
        try:
            save_pair(request.out, outcomes, few=allocation[robot][task] == "few")
        except FileExistsError as err:
            save_pair_error(request.out, robot, task, None, f"FileExistsError: {err}")


if __name__ == "__main__":
    runner.evaluate_pairs = fake_evaluate_pairs
    request = runner.EvalRequest(policy="random", pairs=PAIRS, out=sys.argv[1], episodes=2)
    runner.run_evaluation(request, progress=False)
    from motif_rl.eval.resume import pair_errors

    errors = pair_errors(sys.argv[1])
    print("errors:", errors, flush=True)
    sys.exit(1 if errors else 0)
