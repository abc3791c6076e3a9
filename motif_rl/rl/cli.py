"""``motif-rl residual --policy CKPT --robot R --task T --steps N [--algo sac|ppo] [--out DIR]
[--resume] [key=value ...]``.

``policy.*`` words are test-time settings of the base ``--policy``, as in ``motif-rl eval
--policy CKPT policy.actor.n_action_steps=12``: they go into ``base_test_time``
(``motif_rl.rl.base_settings``).

Imports only argparse and the stdlib at module level; the handler imports the rest.
"""

from __future__ import annotations

import dataclasses
import sys


def cmd_residual(args) -> int:
    from motif_rl.checkpoint import CheckpointError
    from motif_rl.config.overrides import ConfigError, apply_overrides
    from motif_rl.config.residual import ResidualConfig
    from motif_rl.eval.policies import PolicyError
    from motif_rl.rl.base_settings import split_base_words
    from motif_rl.rl.train import EvaluationError, ResumeError, train_residual

    try:
        cfg = ResidualConfig(policy=args.policy, robot=args.robot, task=args.task, algo=args.algo)
        overrides, base_words = split_base_words(args.overrides)
        cfg = apply_overrides(
            cfg, [*(["steps=" + str(args.steps)] if args.steps is not None else []), *overrides]
        )
        if base_words:
            cfg = dataclasses.replace(cfg, base_test_time=[*cfg.base_test_time, *base_words])
        from motif_rl.embodiment import get_embodiment
        from motif_rl.envs.spec import list_tasks

        get_embodiment(cfg.robot)
        if cfg.task not in list_tasks():
            raise KeyError(f"unknown task {cfg.task!r}; available tasks: {', '.join(list_tasks())}")
        out = args.out or f"runs/residual/{cfg.robot}-{cfg.task}-{cfg.algo}"
        report = train_residual(cfg, out, resume=args.resume)
    except (
        ConfigError,
        ResumeError,
        EvaluationError,
        PolicyError,
        CheckpointError,
        ValueError,
        KeyError,
    ) as err:
        print(f"error: {err.args[0] if isinstance(err, KeyError) else err}", file=sys.stderr)
        return 1
    from motif_rl.rl.report import report_markdown

    print(report_markdown(report))
    print(
        f"[residual] refined policy: {report['policy_checkpoint']} (motif-rl eval --policy {out})"
    )
    print(f"[residual] report, curve and TensorBoard logs in {out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "residual",
        help=(
            "refine a frozen policy on one (robot, task) pair with residual RL (stable-baselines3)"
        ),
        description=(
            "Evaluate the base policy, train a bounded residual with SB3 SAC (or PPO), "
            "checkpoint periodically, evaluate the refined policy with motif-rl eval's code and "
            "seeds, and write a before/after report. Overrides are dotted key=value words "
            "(e.g. alpha=0.2 sac.learning_rate=1e-3 eval_episodes=20); policy.* words are "
            "test-time settings of the base policy, as motif-rl eval's (e.g. "
            "policy.actor.n_action_steps=12)."
        ),
    )
    p.add_argument(
        "--policy",
        required=True,
        help="base policy: a policy checkpoint dir (the MOTIF actor) or 'hold'",
    )
    p.add_argument("--robot", required=True, help="target robot, e.g. widowxai")
    p.add_argument("--task", required=True, help="target task, e.g. StackCube")
    p.add_argument(
        "--steps", type=int, default=None, help="training env steps (default: the config's 100000)"
    )
    p.add_argument("--algo", default="sac", help="sac (default) or ppo")
    p.add_argument(
        "--out", default=None, help="run directory (default: runs/residual/<robot>-<task>-<algo>)"
    )
    p.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its latest checkpoint"
    )
    p.add_argument(
        "overrides",
        nargs="*",
        metavar="key=value",
        help="config overrides (see docs/residual.md); policy.* words set the base policy's "
        "test-time settings: policy.actor.n_action_steps (1..H_a), policy.actor.noise_seed, "
        "policy.flow.inference_steps, policy.flow.integrator (euler|rk4)",
    )
    p.set_defaults(func=cmd_residual)
