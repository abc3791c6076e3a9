"""``motif-rl config show``: a resolved recipe, one line per field: its value, where the value came
from and the field's help (the comment above the field, :func:`motif_rl.config.help.field_help`).

Sources: ``default`` (the dataclass), ``preset:<name>`` (a file under ``recipes/presets/`` in the
``base:`` chain), ``recipe:<name>`` (a recipe file in the chain; the most derived file that sets
the key wins) and ``override`` (a dotted ``key=value`` word).

    data.shots = 3    [recipe:quickstart]  K: a "few" pair keeps its first K demonstrations ...
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from motif_rl.config.help import field_help
from motif_rl.config.loader import DP_SECTION, find_recipe, load_recipe_sections
from motif_rl.config.overrides import ConfigError, parse_overrides

DEFAULT = "default"
OVERRIDE = "override"


@dataclass(frozen=True)
class FieldLine:
    """One resolved leaf field."""

    key: str
    value: Any
    source: str
    help: str


def recipe_chain(name: str) -> list[tuple[str, dict]]:
    """``[(label, raw mapping), ...]`` of a recipe's ``base:`` chain, base-most first; label is
    ``preset:<stem>`` or ``recipe:<stem>``."""
    chain: list[tuple[str, dict]] = []
    seen: set[str] = set()
    current: str | None = name
    while current is not None:
        path = find_recipe(str(current))
        if str(path) in seen:
            raise ConfigError(f"recipe base chain loops at {path}")
        seen.add(str(path))
        data = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(data, dict):
            raise ConfigError(f"recipe {path} must be a YAML mapping")
        kind = "preset" if Path(path).parent.name == "presets" else "recipe"
        chain.append((f"{kind}:{Path(path).stem}", data))
        current = data.get("base")
    return chain[::-1]


def _sets(raw: dict, key: str) -> bool:
    node: Any = raw
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def _leaves(cfg, prefix: str = ""):
    """``(dotted key, value, help)`` of every non-dataclass field, in declaration order."""
    hints = typing.get_type_hints(type(cfg))
    helps = field_help(type(cfg))
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(hints.get(f.name)) and dataclasses.is_dataclass(value):
            yield from _leaves(value, key + ".")
        else:
            yield key, value, helps.get(f.name, "")


def source_of(key: str, chain: list[tuple[str, dict]], overridden: list[str]) -> str:
    """Where ``key``'s value came from (see the module docstring)."""
    for word in overridden:
        if word == key or word.startswith(key + ".") or key.startswith(word + "."):
            return OVERRIDE
    for label, raw in reversed(chain):
        if _sets(raw, key):
            return label
    return DEFAULT


def resolve(name: str, overrides: list[str] | tuple[str, ...] = ()) -> list[FieldLine]:
    """Every leaf field of recipe ``name`` (RecipeConfig, then ``baseline_dp.*``) with its
    value, source and help."""
    cfg, dp = load_recipe_sections(name, overrides)
    chain = recipe_chain(name)
    overridden = [k for k, _ in parse_overrides(overrides)]
    lines = []
    for key, value, text in [*_leaves(cfg), *_leaves(dp, DP_SECTION + ".")]:
        source = source_of(key, chain, overridden)
        if key == "name" and source == DEFAULT:
            source = chain[-1][0]  # the recipe's file name
        lines.append(FieldLine(key, value, source, text))
    return lines


def format_value(value: Any) -> str:
    """A value as one line of YAML (flow style)."""
    if isinstance(value, str):
        return value if value and value.strip() == value else repr(value)
    text = yaml.safe_dump(value, default_flow_style=True, sort_keys=False, width=10**6).strip()
    return text.removesuffix("\n...").strip()


def format_lines(lines: list[FieldLine], only: str | None = None) -> str:
    """The table ``config show`` prints; ``only``: keys under this dotted prefix."""
    if only:
        lines = [ln for ln in lines if ln.key == only or ln.key.startswith(only.rstrip(".") + ".")]
    if not lines:
        raise ConfigError(f"no field matches {only!r}; try a section such as data or tokenizer")
    left = [f"{ln.key} = {format_value(ln.value)}" for ln in lines]
    width = min(max(len(t) for t in left), 60)
    src_width = max(len(ln.source) for ln in lines) + 2
    out = []
    for text, ln in zip(left, lines):
        out.append(f"{text:<{width}}  {'[' + ln.source + ']':<{src_width}}  {ln.help}".rstrip())
    return "\n".join(out)


def section_fields(cls, prefix: str) -> str:
    """The fields of config dataclass ``cls`` (dotted under ``prefix``) with their defaults and
    help: what ``motif-rl train <stage> --help`` lists."""
    rows = [(key, format_value(value), text) for key, value, text in _leaves(cls(), prefix + ".")]
    width = min(max(len(f"{k} = {v}") for k, v, _ in rows), 60)
    body = "\n".join(f"  {f'{k} = {v}':<{width}}  {t}".rstrip() for k, v, t in rows)
    return (
        f"fields of this stage (key=value overrides; defaults shown, a recipe may change them - "
        f"`motif-rl config show --recipe NAME --only {prefix}` shows the resolved values):\n" + body
    )
