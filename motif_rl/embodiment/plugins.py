"""Robot plugins: modules that register robots (``register_embodiment``) when imported.

Three ways to name them, imported in this order (each module once per process):

1. the ``motif_rl.robots`` entry-point group of installed packages, sorted by entry name::

       [project.entry-points."motif_rl.robots"]
       so100 = "motif_so100"            # a module, or "pkg.mod:register" (a callable, called)

2. ``$MOTIF_PLUGINS``: comma-separated module names (``MOTIF_PLUGINS=my_robot,other``);
3. ``motif-rl --plugin MODULE`` (repeatable), which also appends to ``$MOTIF_PLUGINS`` so that
   every child process (spawned demo/eval workers, torchrun ranks, SB3 envs) imports it too.

The registry calls :func:`autoload_plugins` on its first look-up, so any process that looks a
robot up, worker processes included, sees the same robots without further code.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Iterable

ENTRY_POINT_GROUP = "motif_rl.robots"
PLUGIN_ENV = "MOTIF_PLUGINS"

_loaded: list[str] = []  # modules / entry points imported so far, in order
_autoloaded = False


class PluginError(ImportError):
    """A robot plugin that cannot be imported (the message names it and where it came from)."""


def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def env_plugins() -> list[str]:
    """Module names listed in ``$MOTIF_PLUGINS``."""
    return _csv(os.environ.get(PLUGIN_ENV, ""))


def _import(module: str, origin: str) -> None:
    if module in _loaded:
        return
    _loaded.append(module)
    try:
        if module.endswith(".json"):  # a data-only robot file (embodiment/data_only.py)
            from motif_rl.embodiment.data_only import register_data_only_file

            register_data_only_file(module)
        else:
            importlib.import_module(module)
    except Exception as err:  # noqa: BLE001  (a plugin may fail in any way: name it)
        _loaded.remove(module)
        raise PluginError(
            f"robot plugin {module!r} ({origin}) failed to import: {type(err).__name__}: {err}; "
            "check that it is installed or on PYTHONPATH (docs/embodiments.md, 'Adding a robot')"
        ) from err


def _load_entry_points() -> None:
    from importlib.metadata import entry_points

    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: (e.name, e.value)):
        key = f"entry point {ep.name} = {ep.value}"
        if key in _loaded:
            continue
        _loaded.append(key)
        try:
            target = ep.load()
            if ep.attr and callable(target):
                target()
        except Exception as err:  # noqa: BLE001
            _loaded.remove(key)
            dist = getattr(getattr(ep, "dist", None), "name", "?")
            raise PluginError(
                f"robot plugin {ep.value!r} (entry point {ep.name!r} of the installed package "
                f"{dist!r}, group {ENTRY_POINT_GROUP}) failed: {type(err).__name__}: {err}"
            ) from err


def autoload_plugins() -> None:
    """Import the entry-point and ``$MOTIF_PLUGINS`` plugins once per process (re-entrant)."""
    global _autoloaded
    if _autoloaded:
        return
    _autoloaded = True  # before importing: a plugin that looks robots up must not recurse
    _load_entry_points()
    for module in env_plugins():
        _import(module, f"${PLUGIN_ENV}")


def load_plugins(modules: Iterable[str] = ()) -> list[str]:
    """Import the automatic plugins, then ``modules`` (``--plugin``); export ``modules`` in
    ``$MOTIF_PLUGINS`` for child processes. Returns everything loaded so far, in order."""
    modules = [m for m in modules if m]
    autoload_plugins()
    for module in modules:
        _import(module, "--plugin")
    listed = env_plugins()
    extra = [m for m in modules if m not in listed]
    if extra:
        os.environ[PLUGIN_ENV] = ",".join(listed + extra)
    return list(_loaded)


def loaded_plugins() -> list[str]:
    """Plugins imported in this process so far."""
    return list(_loaded)
