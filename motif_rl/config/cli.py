"""``motif-rl config show --recipe NAME [--only PREFIX] [key=value ...]`` (config/show.py).
Imports only argparse at module level."""

from __future__ import annotations

import sys


def cmd_config_show(args) -> int:
    from motif_rl.config.overrides import ConfigError
    from motif_rl.config.show import format_lines, resolve

    try:
        text = format_lines(resolve(args.recipe, args.overrides), only=args.only)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(text)
    return 0


def register(subparsers) -> None:
    """Add the ``config`` command group."""
    config = subparsers.add_parser("config", help="inspect configurations").add_subparsers(
        dest="config_command", required=True
    )
    p = config.add_parser(
        "show",
        help="the resolved recipe: each field's value, its source (default, preset, recipe, "
        "override) and its help",
    )
    p.add_argument("--recipe", required=True, help="recipe name under recipes/ or a .yaml path")
    p.add_argument("--only", default=None, help="only keys under this prefix, e.g. data")
    p.add_argument(
        "overrides", nargs="*", metavar="key=value", help="dotted overrides, e.g. data.shots=5"
    )
    p.set_defaults(func=cmd_config_show)
