"""The robot table: robot name -> ``robot_id``, as stored in every checkpoint.

``robot_id`` is a robot's position in the registry, which depends on which plugins a process
imported and in which order. So every checkpoint records the table it was trained with
(``manifest.json["robot_table"]``, a list of names: row i = ``robot_id`` i), and loaders map
the checkpoint's per-robot rows onto this process's ids by name (:func:`table_rows`).
"""

from __future__ import annotations

from collections.abc import Sequence

from motif_rl.embodiment.registry import list_embodiments


class RobotTableError(ValueError):
    """A saved robot table that cannot be mapped onto this process's robots."""


def robot_table() -> list[str]:
    """This process's table: registered robot names, row i = ``robot_id`` i."""
    return list_embodiments()


def check_robot_table(saved: Sequence[str], where: str = "", needed: Sequence[str] = ()) -> None:
    """Raise :class:`RobotTableError` unless every robot of ``saved`` (and every robot in
    ``needed``) is registered here and ``saved`` names each robot once."""
    saved = list(saved)
    if not all(isinstance(n, str) for n in saved) or len(set(saved)) != len(saved):
        raise RobotTableError(
            f"{where}: the robot table {saved} is not a list of distinct robot names"
        )
    here = set(robot_table())
    missing = [n for n in dict.fromkeys([*saved, *needed]) if n not in here]
    if missing:
        raise RobotTableError(
            f"{where} was trained with robot(s) {', '.join(missing)}, which are not registered "
            f"in this process (registered: {', '.join(robot_table())}): load the plugin that "
            "registers them (`motif-rl --plugin MODULE`, $MOTIF_PLUGINS or its installed "
            "'motif_rl.robots' entry point; docs/embodiments.md)"
        )
    absent = [n for n in needed if n not in saved]
    if absent:
        raise RobotTableError(
            f"{where} was trained without robot(s) {', '.join(absent)} (its robots: "
            f"{', '.join(saved)})"
        )


def table_rows(saved: Sequence[str], where: str = "") -> list[int]:
    """For each ``robot_id`` of this process, the row of that robot in ``saved`` (-1 if the
    checkpoint has none). Identity when the tables agree."""
    check_robot_table(saved, where)
    index = {name: i for i, name in enumerate(saved)}
    return [index.get(name, -1) for name in robot_table()]


def tables_agree(saved: Sequence[str]) -> bool:
    """Whether ``saved`` is exactly this process's table (the common case: nothing to map)."""
    return list(saved) == robot_table()
