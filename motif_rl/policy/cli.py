"""``motif-rl train policy`` and ``motif-rl train baseline-dp`` (handlers import torch lazily).

Registered by ``motif_rl/train/cli.py``'s ``register`` (``add_train_parsers(train)``).
"""

from __future__ import annotations

from motif_rl.train.command import add_stage_arguments, run_stage_command


def cmd_train_policy(args) -> int:
    from pathlib import Path

    def load():
        from motif_rl.policy.recipe import load_policy_recipe

        return load_policy_recipe(args.recipe, args.overrides)

    def train(loaded):
        from motif_rl.policy.conditioning import load_conditioning
        from motif_rl.policy.train import train_policy

        cfg, pcfg = loaded
        out = (
            Path(args.out)
            if args.out
            else Path("runs")
            / cfg.name
            / ("policy" if pcfg.motif == "predicted" else f"policy_{pcfg.motif}")
        )
        return train_policy(
            cfg,
            pcfg,
            load_conditioning(args.predictor),
            out,
            resume=args.resume,
            progress=not args.no_progress,
        )

    return run_stage_command(args, "policy", load, train, extra_options=("predictor",))


def cmd_train_baseline_dp(args) -> int:
    from pathlib import Path

    def load():
        from motif_rl.baselines.diffusion_policy import DiffusionPolicyConfig, cpu_dp_config
        from motif_rl.config import apply_overrides, load_recipe
        from motif_rl.policy.recipe import _preset_of

        dp_words = [
            w[len("baseline_dp.") :] for w in args.overrides if w.startswith("baseline_dp.")
        ]
        cfg = load_recipe(
            args.recipe, [w for w in args.overrides if not w.startswith("baseline_dp.")]
        )
        base = cpu_dp_config() if _preset_of(args.recipe) == "cpu" else DiffusionPolicyConfig()
        return cfg, apply_overrides(base, dp_words)

    def train(loaded):
        from motif_rl.baselines.train import train_diffusion_policy

        cfg, dcfg = loaded
        return train_diffusion_policy(
            cfg,
            dcfg,
            Path(args.out) if args.out else Path("runs") / cfg.name / "baseline_dp",
            resume=args.resume,
            progress=not args.no_progress,
        )

    return run_stage_command(args, "baseline-dp", load, train)


def add_train_parsers(train_subparsers) -> None:
    """Add ``policy`` and ``baseline-dp`` under ``motif-rl train``."""
    p = train_subparsers.add_parser(
        "policy", help="Stage III: the motif-conditioned flow-matching DiT policy"
    )
    predictor = lambda q: q.add_argument(  # noqa: E731
        "--predictor",
        required=True,
        help="the frozen Stage II checkpoint (its tokenizer comes with it)",
    )
    add_stage_arguments(
        p,
        "runs/<recipe>/policy[_<motif>]",
        "policy.motif=none policy.train.epochs=2",
        extra=predictor,
    )
    p.set_defaults(func=cmd_train_policy)
    q = train_subparsers.add_parser(
        "baseline-dp", help="the Diffusion Policy baseline on the same data and split"
    )
    add_stage_arguments(q, "runs/<recipe>/baseline_dp", "baseline_dp.ddim_steps=8")
    q.set_defaults(func=cmd_train_baseline_dp)
