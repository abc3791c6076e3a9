"""Registry of embodiments by name. Registering a name twice is an error.

The first look-up imports the robot plugins (``motif_rl.embodiment.plugins``): the built-in
robots come first (panda, xarm6, widowxai), then plugin robots in plugin order.
"""

from __future__ import annotations

from motif_rl.embodiment.plugins import autoload_plugins
from motif_rl.embodiment.spec import EmbodimentSpec

_REGISTRY: dict[str, EmbodimentSpec] = {}


def register_embodiment(spec: EmbodimentSpec) -> EmbodimentSpec:
    """Add ``spec`` to the registry under ``spec.name``."""
    if spec.name in _REGISTRY:
        raise ValueError(f"embodiment {spec.name!r} is already registered")
    _REGISTRY[spec.name] = spec
    return spec


def get_embodiment(name: str) -> EmbodimentSpec:
    """The spec registered as ``name``; unknown names list the valid ones."""
    if name not in _REGISTRY:
        autoload_plugins()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(
            f"unknown robot {name!r}; registered robots: {', '.join(list_embodiments())} "
            "(a robot of your own: load its plugin with `motif-rl --plugin MODULE`, "
            "$MOTIF_PLUGINS or a 'motif_rl.robots' entry point; docs/embodiments.md)"
        ) from None


def list_embodiments() -> list[str]:
    """Registered names, in registration order: the built-in robots (the order of the paper's
    tables), then plugin robots. This order is the process's robot table (``robot_id``)."""
    autoload_plugins()
    return list(_REGISTRY)


def robot_index(name: str) -> int:
    """Integer id of a robot in this process (its registration order), used as ``robot_id``.

    Ids are only meaningful together with the table they index: checkpoints store
    ``list_embodiments()`` (``motif_rl.embodiment.table``) and map by name on load.
    """
    get_embodiment(name)
    return list_embodiments().index(name)
