"""Dict <-> dataclass conversion with type checks, and dotted ``key=value`` overrides.

Every value is checked against the field's annotation; unknown keys are rejected with the
list of valid ones. Validation (``__post_init__``) re-runs on every rebuilt config.
"""

from __future__ import annotations

import copy
import dataclasses
import re
import typing
from typing import Any

import yaml


class ConfigError(ValueError):
    """A recipe, override or config dict that does not fit the schema (the message says how to
    fix it)."""


def yaml_problem(err: Exception) -> str:
    """``line L, column C: <problem>`` of a YAML error (one line, no traceback)."""
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    return f"line {mark.line + 1}, column {mark.column + 1}: {problem}" if mark else problem


def _glued(value) -> bool:
    """A mapping parsed from ``{a:{b:c}}`` (no space after the colons): YAML reads ``b:c`` as one
    key with no value."""
    if isinstance(value, dict):
        return any(
            (isinstance(k, str) and ":" in k) or v is None or _glued(v) for k, v in value.items()
        )
    if isinstance(value, list):
        return any(_glued(v) for v in value)
    return False


def parse_yaml_value(text: str, key: str) -> Any:
    """A command-line value as YAML; a ConfigError (not a traceback) when it is not valid YAML.

    ``{panda:{PushCube:full}}`` (a shell word without spaces) is read as
    ``{panda: {PushCube: full}}``.
    """
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(
            f"override {key}={text}: not valid YAML ({yaml_problem(err)}); write lists as "
            f"{key}=[0.9,0.99] and mappings as {key}={{a: 1}}, quoting the word for the shell"
        ) from None
    if text.lstrip().startswith(("{", "[")) and _glued(value):
        spaced = re.sub(r":(?=\S)", ": ", text)
        try:
            fixed = yaml.safe_load(spaced)
        except yaml.YAMLError:
            return value
        if not _glued(fixed):
            return fixed
    return value


def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _type_name(hint) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")


def coerce(value: Any, hint: Any, key: str) -> Any:
    """``value`` (a YAML/JSON object, or a command-line string) converted to ``hint`` or a
    ConfigError."""
    origin = typing.get_origin(hint)
    if isinstance(value, str) and hint is not str:
        if hint is float:
            try:
                return float(value)
            except ValueError:
                raise ConfigError(f"{key} expects a number, got {value!r}") from None
        value = parse_yaml_value(value, key) if value.strip() else value
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{key} expects true/false, got {value!r}")
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"{key} expects an integer, got {value!r}")
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise ConfigError(f"{key} expects a number, got {value!r}")
    if hint is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"{key} expects a string, got {value!r}")
    if origin in (list, tuple):
        (item,) = typing.get_args(hint)[:1]
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key} expects a list like [1, 2], got {value!r}")
        return [coerce(v, item, f"{key}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        key_t, val_t = typing.get_args(hint)
        if not isinstance(value, dict):
            raise ConfigError(f"{key} expects a mapping, got {value!r}")
        return {
            coerce(k, key_t, f"{key} key"): coerce(v, val_t, f"{key}.{k}") for k, v in value.items()
        }
    raise ConfigError(f"{key}: unsupported field type {_type_name(hint)}")


def deep_merge(base: dict[str, Any], top: dict[str, Any] | None) -> dict[str, Any]:
    """A copy of ``base`` with ``top`` merged in: mappings merge key by key, other values
    replace."""
    out = copy.deepcopy(base)
    for key, value in (top or {}).items():
        both = isinstance(value, dict) and isinstance(out.get(key), dict)
        out[key] = deep_merge(out[key], value) if both else copy.deepcopy(value)
    return out


def from_dict(cls, data: dict[str, Any] | None, prefix: str = ""):
    """Build dataclass ``cls`` from ``data`` (missing keys keep their defaults; unknown keys
    fail)."""
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix or 'config'} must be a mapping, got {data!r}")
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = prefix.rstrip(".") or "the recipe"
        raise ConfigError(
            f"unknown key(s) {', '.join(prefix + u for u in unknown)} in {where}; valid keys: "
            f"{', '.join(prefix + f for f in fields)}"
        )
    kwargs = {}
    for name, value in data.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            kwargs[name] = from_dict(hint, value, prefix=f"{prefix}{name}.")
        else:
            kwargs[name] = coerce(value, hint, prefix + name)
    try:
        return cls(**kwargs)
    except ValueError as err:
        if isinstance(err, ConfigError):
            raise
        raise ConfigError(str(err)) from None


def to_dict(cfg) -> dict[str, Any]:
    """Plain nested dict (JSON/YAML-ready) of a config dataclass."""
    return dataclasses.asdict(cfg)


def valid_keys(cls, prefix: str = "") -> list[str]:
    """Every dotted leaf key of ``cls`` (``tokenizer.model.d_model``, ...)."""
    keys = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            keys += valid_keys(hints[f.name], prefix=f"{prefix}{f.name}.")
        else:
            keys.append(prefix + f.name)
    return keys


def dotted_parent(data: dict[str, Any], dotted: str) -> tuple[dict[str, Any] | None, str]:
    """``(the dict holding dotted's last part, that part)`` in the nested dict ``data``; the dict
    is None when a section on the way is missing or not a mapping."""
    *sections, name = dotted.split(".")
    node: Any = data
    for part in sections:
        node = node.get(part) if isinstance(node, dict) else None
    return (node if isinstance(node, dict) else None), name


def set_dotted(data: dict[str, Any], cls, dotted: str, raw: Any) -> None:
    """Set ``dotted`` (``a.b.c``) in the nested dict ``data`` of dataclass ``cls``, type-checked."""
    parts = dotted.split(".")
    node, node_cls, hint = data, cls, None
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        here = ".".join(parts[: i + 1])
        if node_cls is not None:
            hints = _hints(node_cls)
            if part not in hints:
                raise ConfigError(
                    f"unknown config key {here!r}; valid keys: {', '.join(valid_keys(cls))}"
                )
            hint = hints[part]
            if dataclasses.is_dataclass(hint):
                if last:
                    raise ConfigError(
                        f"{here} is a section; set one of its keys, e.g. "
                        f"{valid_keys(hint, here + '.')[0]}=..."
                    )
                node, node_cls = node.setdefault(part, {}), hint
                continue
            node_cls = None
        else:  # inside a dict-valued field (e.g. data.allocation.panda)
            if typing.get_origin(hint) is not dict or not isinstance(node, dict):
                raise ConfigError(f"{here}: {'.'.join(parts[:i])} is not a mapping")
            if part not in node:
                raise ConfigError(
                    f"unknown key {here!r}; valid: "
                    f"{', '.join('.'.join(parts[:i]) + '.' + k for k in node)}"
                )
            hint = typing.get_args(hint)[1]
        if last:
            node[part] = coerce(raw, hint, here)
        else:
            node = node[part]


def parse_overrides(words: list[str] | tuple[str, ...]) -> list[tuple[str, str]]:
    """``["a.b=1", ...]`` -> ``[("a.b", "1"), ...]``; a word without ``=`` is an error."""
    pairs = []
    for word in words:
        key, sep, value = word.partition("=")
        if not sep or not key:
            raise ConfigError(
                f"override {word!r} is not of the form key=value (e.g. tokenizer.train.epochs=2)"
            )
        pairs.append((key.strip(), value))
    return pairs


def parse_args_with_overrides(parser, argv: list[str] | None = None):
    """``parser.parse_args(argv)``, except that ``key=value`` words may come anywhere after the
    subcommand (``train tokenizer --recipe cpu a=1 --no-progress b=2``): argparse stops taking
    positionals at the first option after them, so the stragglers are appended to
    ``args.overrides`` of the commands that have one. Other unknown words are argparse errors."""
    args, extra = parser.parse_known_args(argv)
    if extra:
        words = [w for w in extra if not w.startswith("-") and "=" in w]
        others = [w for w in extra if w not in words]
        if others or not hasattr(args, "overrides"):
            parser.error(f"unrecognized arguments: {' '.join(others or extra)}")
        args.overrides = [*(args.overrides or []), *words]
    return args


def apply_overrides(cfg, words: list[str] | tuple[str, ...]):
    """A new, validated config: ``cfg`` with the dotted ``key=value`` ``words`` applied in order."""
    data = copy.deepcopy(to_dict(cfg))
    for key, value in parse_overrides(words):
        set_dotted(data, type(cfg), key, value)
    return from_dict(type(cfg), data)
