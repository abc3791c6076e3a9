"""Embodiments: typed robot specs, the registry they live in, robot plugins, the robot table."""

from motif_rl.embodiment import robots as _robots  # noqa: F401  (registers the built-in robots)
from motif_rl.embodiment.plugins import (
    ENTRY_POINT_GROUP,
    PLUGIN_ENV,
    PluginError,
    load_plugins,
)
from motif_rl.embodiment.registry import (
    get_embodiment,
    list_embodiments,
    register_embodiment,
    robot_index,
)
from motif_rl.embodiment.spec import EmbodimentSpec
from motif_rl.embodiment.table import (
    RobotTableError,
    check_robot_table,
    robot_table,
    table_rows,
    tables_agree,
)

__all__ = [
    "ENTRY_POINT_GROUP",
    "EmbodimentSpec",
    "PLUGIN_ENV",
    "PluginError",
    "RobotTableError",
    "check_robot_table",
    "get_embodiment",
    "list_embodiments",
    "load_plugins",
    "register_embodiment",
    "robot_index",
    "robot_table",
    "table_rows",
    "tables_agree",
]
