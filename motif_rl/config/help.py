"""The help text of config fields: the ``# comment`` lines written directly above each field.

@dataclass
class TrainConfig:
    # windows per optimiser step            <- field_help(TrainConfig)["batch_size"]
    batch_size: int = 128
"""

from __future__ import annotations

import dataclasses
import inspect
import textwrap
from functools import cache


@cache
def field_help(cls) -> dict[str, str]:
    """``{field name: its comment}`` of dataclass ``cls`` ("" for a field without one)."""
    lines = textwrap.dedent(inspect.getsource(cls)).splitlines()
    names = {f.name for f in dataclasses.fields(cls)}
    out: dict[str, str] = {}
    pending: list[str] = []
    for line in lines[1:]:
        text = line.strip()
        indent = len(line) - len(line.lstrip())
        if text.startswith("#") and indent == 4:
            pending.append(text.lstrip("#").strip())
            continue
        head = text.split(":", 1)[0]
        if indent == 4 and head in names and ":" in text and head not in out:
            trailing = text.split("  # ", 1)[1].strip() if "  # " in text else ""
            out[head] = " ".join([*pending, trailing]).strip()
        pending = []
    return {name: out.get(name, "") for name in (f.name for f in dataclasses.fields(cls))}
