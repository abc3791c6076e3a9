"""``motif-rl train policy`` and ``motif-rl train baseline-dp`` (handlers import torch lazily).

Wiring (in ``motif_rl/train/cli.py``'s ``register``, replacing the ``policy`` stub)::

    from motif_rl.policy.cli import add_train_parsers
    add_train_parsers(train)
"""

from __future__ import annotations

import sys

from motif_rl.distributed.launch import (
    add_nproc_option,
    command_words,
    is_main_process,
    relaunch,
    should_relaunch,
)


def cmd_train_policy(args) -> int:
    if should_relaunch(args.nproc):  # --nproc N: the same command in N torchrun processes
        return relaunch(args.nproc, command_words(args, ["train", "policy"], ("recipe", "predictor", "out"), ("resume", "no_progress")))
    from pathlib import Path

    from motif_rl.config import ConfigError
    from motif_rl.distributed import shutdown
    from motif_rl.policy.conditioning import load_conditioning
    from motif_rl.policy.recipe import load_policy_recipe
    from motif_rl.policy.train import train_policy
    from motif_rl.train.checkpoint import CheckpointError
    from motif_rl.train.tokenizer import NonFiniteLossError

    try:
        cfg, pcfg = load_policy_recipe(args.recipe, args.overrides)
    except (ConfigError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("runs") / cfg.name / ("policy" if pcfg.motif == "predicted" else f"policy_{pcfg.motif}")
    try:
        conditioning = load_conditioning(args.predictor)
        final = train_policy(cfg, pcfg, conditioning, out, resume=args.resume, progress=not args.no_progress)
    except (CheckpointError, FileExistsError, NonFiniteLossError, RuntimeError, ValueError, KeyError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        shutdown()  # leave the torchrun process group, if any
    if is_main_process():
        print(f"[train policy] done: {final}")
    return 0


def cmd_train_baseline_dp(args) -> int:
    if should_relaunch(args.nproc):  # --nproc N: the same command in N torchrun processes
        return relaunch(args.nproc, command_words(args, ["train", "baseline-dp"], ("recipe", "out"), ("resume", "no_progress")))
    from pathlib import Path

    from motif_rl.baselines.diffusion_policy import DiffusionPolicyConfig, cpu_dp_config
    from motif_rl.baselines.train import train_diffusion_policy
    from motif_rl.config import ConfigError, apply_overrides, load_recipe
    from motif_rl.distributed import shutdown
    from motif_rl.train.checkpoint import CheckpointError
    from motif_rl.train.tokenizer import NonFiniteLossError

    dp_words = [w[len("baseline_dp.") :] for w in args.overrides if w.startswith("baseline_dp.")]
    try:
        cfg = load_recipe(args.recipe, [w for w in args.overrides if not w.startswith("baseline_dp.")])
        from motif_rl.policy.recipe import _preset_of

        base = cpu_dp_config() if _preset_of(args.recipe) == "cpu" else DiffusionPolicyConfig()
        dcfg = apply_overrides(base, dp_words)
    except (ConfigError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("runs") / cfg.name / "baseline_dp"
    try:
        final = train_diffusion_policy(cfg, dcfg, out, resume=args.resume, progress=not args.no_progress)
    except (CheckpointError, FileExistsError, NonFiniteLossError, RuntimeError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        shutdown()  # leave the torchrun process group, if any
    if is_main_process():
        print(f"[train baseline-dp] done: {final}")
    return 0


def add_train_parsers(train_subparsers) -> None:
    """Add ``policy`` and ``baseline-dp`` under ``motif-rl train``."""
    p = train_subparsers.add_parser("policy", help="Stage III: the motif-conditioned flow-matching DiT policy")
    p.add_argument("--recipe", required=True, help="recipe name under recipes/ (e.g. cpu, paper) or a .yaml path")
    p.add_argument("--predictor", required=True, help="the frozen Stage II checkpoint (its tokenizer comes with it)")
    p.add_argument("--out", default=None, help="run folder (default: runs/<recipe>/policy[_<motif>])")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its latest checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_nproc_option(p)
    p.add_argument("overrides", nargs="*", metavar="key=value", help="dotted overrides, e.g. policy.motif=none policy.train.epochs=2")
    p.set_defaults(func=cmd_train_policy)
    q = train_subparsers.add_parser("baseline-dp", help="the Diffusion Policy baseline on the same data and split")
    q.add_argument("--recipe", required=True, help="recipe name under recipes/ or a .yaml path")
    q.add_argument("--out", default=None, help="run folder (default: runs/<recipe>/baseline_dp)")
    q.add_argument("--resume", action="store_true", help="continue the run in --out from its latest checkpoint")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_nproc_option(q)
    q.add_argument("overrides", nargs="*", metavar="key=value", help="dotted overrides, e.g. baseline_dp.ddim_steps=8")
    q.set_defaults(func=cmd_train_baseline_dp)
