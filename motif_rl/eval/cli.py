"""``motif-rl eval --policy CKPT|random ... [KEY=VALUE ...]`` and ``motif-rl report RUN_DIR ...``.

``KEY=VALUE`` words are test-time settings of the checkpoint: a MOTIF policy's (or gt-motif
oracle's) ``policy.actor.n_action_steps``, ``policy.actor.noise_seed``,
``policy.flow.inference_steps``, ``policy.flow.integrator``; a Diffusion Policy baseline's
``baseline_dp.sampler``, ``baseline_dp.ddim_steps``, ``baseline_dp.n_action_steps``,
``baseline_dp.noise_seed``.

Imports only argparse and the stdlib at module level; handlers import the rest.
"""

from __future__ import annotations

import sys


def cmd_eval(args) -> int:
    from motif_rl.distributed.context import launched_by_torchrun
    from motif_rl.eval.distributed import run_distributed_evaluation
    from motif_rl.eval.policies import (
        PolicyError,
        check_observation,
        eval_allocation,
        policy_metadata,
        resolve_test_time,
    )
    from motif_rl.eval.protocol import select_pairs
    from motif_rl.eval.results import ResultsError
    from motif_rl.eval.resume import OutputDirInUse, pair_errors
    from motif_rl.eval.runner import EvalRequest, run_evaluation
    from motif_rl.eval.tables import run_report_markdown
    from motif_rl.io import FolderLocked, OutputPathError

    try:
        allocation, source = eval_allocation(args.policy, args.allocation, args.recipe)
        check_observation(args.policy, args.obs)  # before any process starts: says what to run
        test_time = resolve_test_time(args.policy, args.overrides or [])  # checked here too
        request = EvalRequest(
            policy=args.policy,
            pairs=select_pairs(args.pairs, allocation, source),
            out=args.out,
            episodes=args.episodes,
            workers=args.workers,
            num_envs=args.num_envs,
            seed=args.seed,
            video=args.video,
            obs=args.obs,
            overwrite=args.overwrite,
            pair_timeout_s=args.pair_timeout,
            allocation=allocation,
            metadata={
                **policy_metadata(args.policy),
                **({"method": args.method} if args.method else {}),
            },
            test_time=test_time,
        )
        # Under torchrun the pairs are spread over the ranks; rank 0 writes the reports.
        results = (
            run_distributed_evaluation(request)
            if launched_by_torchrun()
            else run_evaluation(request)
        )
        if results is None:  # a rank > 0: its pairs are in --out, rank 0 reports
            return 0
    except (
        PolicyError,
        OutputDirInUse,
        OutputPathError,
        FolderLocked,
        ResultsError,
        ValueError,
        KeyError,
    ) as err:
        print(f"error: {err.args[0] if isinstance(err, KeyError) else err}", file=sys.stderr)
        errors = pair_errors(args.out) if "request" in locals() and _is_dir(args.out) else []
        for e in errors:
            print(
                f"  {e.get('pair')}: {str(e.get('message', '')).splitlines()[0]}", file=sys.stderr
            )
        return 1
    print(run_report_markdown(results))
    errors = pair_errors(args.out)
    for e in errors:
        print(
            f"[eval] FAILED {e.get('pair')}: {str(e.get('message', '')).splitlines()[0]}",
            file=sys.stderr,
        )
    print(
        f"[eval] results, tables and plots in {args.out}"
        + (f"; videos in {args.out}/videos" if args.video else "")
    )
    return 1 if errors else 0


def _is_dir(path: str) -> bool:
    from pathlib import Path

    return Path(path).is_dir()


def cmd_report(args) -> int:
    from motif_rl.eval.report import merge_runs
    from motif_rl.eval.results import ResultsError

    try:
        written = merge_runs(args.run_dirs, args.out, plots=not args.no_plots)
    except (ResultsError, ValueError, KeyError) as err:
        print(f"error: {err.args[0] if isinstance(err, KeyError) else err}", file=sys.stderr)
        return 1
    for path in written:
        print(f"[report] wrote {path}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "eval",
        help="roll a policy out on (robot, task) pairs and write results.json, tables and plots",
        description="Evaluate a policy checkpoint (or 'random'/'hold') with TorchRL collectors. "
        "Rerunning the same command resumes: finished pairs are kept, crashed ones retried. "
        "A checkpoint is evaluated on the Few/Full split it was trained with (its manifest); "
        "random/hold on --allocation or --recipe's (default: the paper's Table 2a). "
        "One evaluation at a time per --out: a second one waits for the first, then resumes. "
        "KEY=VALUE words change a MOTIF or Diffusion Policy checkpoint's test-time settings "
        "without retraining (another evaluation: use another --out).",
    )
    p.add_argument(
        "--policy",
        required=True,
        help="policy checkpoint directory, 'random' or 'hold' (keeps the arm still)",
    )
    p.add_argument("--pairs", default="all", help="all | few | full | robot:Task,robot:Task,...")
    p.add_argument(
        "--allocation",
        default=None,
        metavar="TABLE|FILE",
        help="Few/Full table for random/hold, e.g. '{panda: {PushCube: few}, my_robot: "
        "{PushCube: full}}', or a YAML/JSON file of one (default: the paper's Table 2a; a "
        "checkpoint always uses its own training split)",
    )
    p.add_argument(
        "--recipe",
        default=None,
        help="take the Few/Full table from this recipe's data.allocation (name or .yaml path)",
    )
    p.add_argument(
        "--episodes", type=int, default=50, help="episodes per pair (default 50, as the paper)"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        help="pairs evaluated in parallel processes (per rank under torchrun)",
    )
    p.add_argument(
        "--num-envs",
        type=int,
        default=1,
        help="envs per pair stepped together: > 1 runs ManiSkill's GPU sim (needs CUDA)",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="base evaluation seed (episode seeds are >= 1,000,000)"
    )
    p.add_argument("--video", type=int, default=0, help="save this many MP4 rollouts per pair")
    p.add_argument(
        "--obs",
        default="state",
        choices=["state", "rgb"],
        help="observations of the envs; must be what the policy was trained on (rgb: a policy "
        "whose Stage II predictor has a vision encoder)",
    )
    p.add_argument("--out", default="eval", help="output directory")
    p.add_argument(
        "--method", default=None, help="method name recorded in results.json (for report)"
    )
    p.add_argument(
        "--pair-timeout", type=float, default=3600.0, help="seconds before a pair counts as hung"
    )
    p.add_argument(
        "--overwrite", action="store_true", help="replace another run's results in --out"
    )
    p.add_argument(
        "overrides",
        nargs="*",
        metavar="KEY=VALUE",
        help="test-time settings of a MOTIF policy (or gt-motif oracle) checkpoint: "
        "policy.actor.n_action_steps (1..H_a), policy.actor.noise_seed, "
        "policy.flow.inference_steps, policy.flow.integrator (euler|rk4), e.g. "
        "policy.actor.n_action_steps=4 policy.flow.inference_steps=8; of a Diffusion Policy "
        "checkpoint: baseline_dp.sampler (ddpm|ddim), baseline_dp.ddim_steps (1..K, with ddim), "
        "baseline_dp.n_action_steps (U-Net: 1..H-To+1), baseline_dp.noise_seed, e.g. "
        "baseline_dp.sampler=ddpm",
    )
    p.set_defaults(func=cmd_eval)

    p = subparsers.add_parser(
        "report",
        help="merge evaluation runs into one comparison table and plot",
        description="Merge several evaluation runs (methods x shot counts) into "
        "comparison.md/.csv/.json and PNG plots. Each RUN_DIR holds a results.json (or "
        "eval/results.json).",
    )
    p.add_argument(
        "run_dirs",
        nargs="+",
        metavar="RUN_DIR",
        help="evaluation output dirs (or results.json files)",
    )
    p.add_argument(
        "--out", default="report", help="folder for the comparison files (default: ./report)"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=cmd_report)
