"""Embodiments: typed robot specs and the registry they live in."""

from motif_rl.embodiment import robots as _robots  # noqa: F401  (registers the built-in robots)
from motif_rl.embodiment.registry import (
    get_embodiment,
    list_embodiments,
    register_embodiment,
    robot_index,
)
from motif_rl.embodiment.spec import EmbodimentSpec

__all__ = [
    "EmbodimentSpec",
    "get_embodiment",
    "list_embodiments",
    "register_embodiment",
    "robot_index",
]
