"""Registry of embodiments by name. Registering a name twice is an error."""

from __future__ import annotations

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
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(
            f"unknown robot {name!r}; registered robots: {', '.join(list_embodiments())}"
        ) from None


def list_embodiments() -> list[str]:
    """Registered names, in registration order (the order of the paper's tables)."""
    return list(_REGISTRY)


def robot_index(name: str) -> int:
    """Stable integer id of a robot (its registration order), used as ``robot_id``."""
    get_embodiment(name)
    return list_embodiments().index(name)
