"""The ``motif-rl`` command line. Overrides are dotted ``key=value`` words after the subcommand
(before, between or after its options).

Commands: ``assets``, ``envs check``, ``demos``, ``train``, ``analyze``, ``eval``, ``report``,
``run``, ``sweep``, ``residual``, ``data``, ``config``, ``serve``.

``motif-rl --plugin MODULE <command> ...`` imports a robot plugin before the command (repeatable,
or comma-separated); installed ``motif_rl.robots`` entry points and ``$MOTIF_PLUGINS`` are
imported too, by every command and every worker process (docs/embodiments.md).

``motif-rl --verbose <command> ...`` shows the third-party messages ``motif_rl.quiet`` drops
(sets ``MOTIF_VERBOSE=1``, which worker processes inherit; docs/output.md).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys


def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def _resolve(names: str, all_names: list[str]) -> list[str]:
    return list(all_names) if names == "all" else _csv(names)


def cmd_assets(args) -> int:
    from motif_rl.assets import AssetError, asset_data_dir, ensure_robot_assets

    robots = None if args.robots == "all" else _csv(args.robots)
    try:
        report = ensure_robot_assets(robots, source=args.source)
    except (AssetError, KeyError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    for robot, how in report.items():
        print(f"[assets] {robot:<10} {how}")
    print(f"[assets] ManiSkill asset dir: {asset_data_dir()}")
    return 0


def cmd_envs_check(args) -> int:
    from motif_rl.embodiment import get_embodiment, list_embodiments
    from motif_rl.envs.check import check_pair, format_row
    from motif_rl.envs.spec import list_tasks

    robots = _resolve(args.robots, list_embodiments())
    tasks = _resolve(args.tasks, list_tasks())
    try:
        for r in robots:
            get_embodiment(r)
        for t in tasks:
            if t not in list_tasks():
                raise KeyError(f"unknown task {t!r}; available tasks: {', '.join(list_tasks())}")
    except KeyError as err:
        print(f"error: {err.args[0]}", file=sys.stderr)
        return 2
    failed = 0
    for r in robots:
        for t in tasks:
            row = check_pair(r, t, obs=args.obs, steps=args.steps, seed=args.seed)
            failed += not row.ok
            print(format_row(row), flush=True)
    total = len(robots) * len(tasks)
    print(f"{total - failed}/{total} pairs OK")
    if args.deep:
        from motif_rl.experts.contract import check_agent_contract, format_contract

        for r in robots:
            rows = check_agent_contract(r, seed=args.seed)
            failed += sum(not c.ok for c in rows)
            print(format_contract(r, rows), flush=True)
    else:
        from motif_rl.envs.check import OK_MEANS

        print(OK_MEANS)
    return 0 if failed == 0 else 1


# Command groups that live next to their code. Each module defines ``register(subparsers)``
# and imports only argparse at module level (heavy imports go inside the handlers).
COMMAND_MODULES = {
    "demos": "motif_rl.demos.cli",
    "train": "motif_rl.train.cli",
    "analyze": "motif_rl.train.cli",
    "eval": "motif_rl.eval.cli",
    "report": "motif_rl.eval.cli",
    "run": "motif_rl.recipes.cli",
    "sweep": "motif_rl.recipes.cli",
    "residual": "motif_rl.rl.cli",
    "data": "motif_rl.lerobot.cli",
    "config": "motif_rl.config.cli",
    "serve": "motif_rl.serve.cli",
}


def _register_command_modules(sub) -> None:
    for module_name in dict.fromkeys(COMMAND_MODULES.values()):
        importlib.import_module(module_name).register(sub)


def leading_options(argv: list[str]) -> list[str]:
    """The words before the command word (global options and their values)."""
    words, i = [], 0
    while i < len(argv) and argv[i].startswith("-"):
        words.append(argv[i])
        if argv[i] == "--plugin" and i + 1 < len(argv):
            words.append(argv[i + 1])
            i += 1
        i += 1
    return words


def plugin_words(argv: list[str]) -> list[str]:
    """The ``--plugin`` values before the command word (comma-separated lists split)."""
    found, i = [], 0
    while i < len(argv) and argv[i].startswith("-"):
        word = argv[i]
        if word == "--plugin" and i + 1 < len(argv):
            found += _csv(argv[i + 1])
            i += 2
            continue
        if word.startswith("--plugin="):
            found += _csv(word.split("=", 1)[1])
        i += 1
    return found


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="motif-rl", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import this robot plugin module first (repeatable; also $MOTIF_PLUGINS and "
        "installed 'motif_rl.robots' entry points); child processes import it too",
    )
    parser.add_argument(
        "--verbose",
        action="store_true",
        help="show the known-harmless third-party warnings motif-rl filters (docs/output.md); "
        "same as MOTIF_VERBOSE=1, which worker processes inherit",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("assets", help="provision robot descriptions into the ManiSkill asset dir")
    p.add_argument("--robots", default="all", help="comma-separated robot names, or 'all'")
    p.add_argument(
        "--source", default=None, help="local asset folder (default: $MOTIF_ASSET_SOURCE)"
    )
    p.set_defaults(func=cmd_assets)

    envs = sub.add_parser("envs", help="environment tools").add_subparsers(
        dest="envs_command", required=True
    )
    p = envs.add_parser("check", help="build, reset and step each (robot, task) pair")
    p.add_argument("--robots", default="all", help="comma-separated robot names, or 'all'")
    p.add_argument("--tasks", default="all", help="comma-separated task names, or 'all'")
    p.add_argument("--obs", default="state", choices=["state", "rgb"])
    p.add_argument("--steps", type=int, default=50, help="random-action steps per pair")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--deep",
        action="store_true",
        help="also check each robot's agent contract in the simulator: TCP link, approach axis, "
        "fingers, grasp command, workspace reach (docs/embodiments.md)",
    )
    p.set_defaults(func=cmd_envs_check)

    _register_command_modules(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from motif_rl.config.overrides import parse_args_with_overrides
    from motif_rl.embodiment import PluginError, load_plugins
    from motif_rl.quiet import VERBOSE_ENV, quiet_third_party

    argv = list(sys.argv[1:] if argv is None else argv)
    if "--verbose" in leading_options(argv):
        os.environ[VERBOSE_ENV] = "1"  # before anything logs; spawned workers inherit it
    quiet_third_party()  # a no-op under --verbose
    try:  # before the parser is built: robots are looked up from here on
        load_plugins(plugin_words(argv))
    except PluginError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    parser = build_parser()
    args = parse_args_with_overrides(parser, argv)  # key=value words anywhere after the command
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
