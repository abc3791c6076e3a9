"""The interleaved Few/Full allocation (paper Table 2a) and ``"robot/Task"`` pair names.

An *allocation* is ``{robot: {task: "few" | "full"}}``: which (robot, task) pairs are
few-shot targets (K demos) and which are full-data sources (50 demos). Evaluation reads
it to know which pairs count towards Transfer; the data pipeline reads the same table
to cut the demos. The pairs of an allocation are the evaluation's pair set S; its "few"
pairs are S_Few (paper §5.2).

    robot      PushCube PlaceSphere PullCube LiftPegUpright PickCube StackCube
    panda      few      few         full     full           full     full
    xarm6      full     full        few      few            full     full
    widowxai   full     full        full     full           few      few
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from motif_rl.data.split import paper_allocation

FEW = "few"
FULL = "full"
NONE = "none"  # a pair left out of the run (motif_rl.data.split); not part of S

# Paper Table 2a (simulation), from the data pipeline's split so both read one table.
PAPER_ALLOCATION: dict[str, dict[str, str]] = paper_allocation()

Allocation = dict[str, dict[str, str]]


def pair_key(robot: str, task: str) -> str:
    """``"panda/PushCube"``: the name of a pair in results.json and on the command line."""
    return f"{robot}/{task}"


def parse_pair_key(key: str) -> tuple[str, str]:
    """``"panda/PushCube"`` -> ``("panda", "PushCube")`` (also accepts ``robot:task``)."""
    for sep in ("/", ":"):
        robot, found, task = key.partition(sep)
        if found and robot and task and sep not in task:
            return robot.strip(), task.strip()
    raise ValueError(f"bad pair name {key!r}: expected 'robot/Task', e.g. 'panda/PushCube'")


def validate_allocation(allocation: Mapping[str, Mapping[str, str]]) -> Allocation:
    """A clean copy of ``allocation`` (values lower-cased, ``"none"`` pairs dropped), or
    ValueError."""
    if not isinstance(allocation, Mapping) or not allocation:
        raise ValueError("allocation must be a non-empty {robot: {task: 'few'|'full'}} table")
    clean: Allocation = {}
    for robot, row in allocation.items():
        if not isinstance(row, Mapping) or not row:
            raise ValueError(
                f"allocation row for robot {robot!r} must be a non-empty {{task: 'few'|'full'}} "
                "table"
            )
        clean[str(robot)] = {}
        for task, kind in row.items():
            value = str(kind).strip().lower()
            if value not in (FEW, FULL, NONE):
                raise ValueError(
                    f"allocation[{robot!r}][{task!r}] = {kind!r}: must be 'few', 'full' or 'none'"
                )
            if value != NONE:
                clean[str(robot)][str(task)] = value
        if not clean[str(robot)]:
            del clean[str(robot)]
    if not clean:
        raise ValueError("allocation has no 'few' or 'full' pair: nothing to evaluate")
    return clean


def allocation_from_manifest(manifest: Mapping) -> Allocation | None:
    """The Few/Full table a run trained with, if recorded: ``manifest["dataset"]["allocation"]``
    (what every ``train`` stage writes), else ``manifest["split"]["allocation"]`` or
    ``manifest["allocation"]``."""
    if not isinstance(manifest, Mapping):
        return None
    for section in (manifest.get("dataset"), manifest.get("split"), manifest):
        table = section.get("allocation") if isinstance(section, Mapping) else None
        if isinstance(table, Mapping) and table:
            return validate_allocation(table)
    return None


def allocation_pairs(allocation: Mapping[str, Mapping[str, str]]) -> list[tuple[str, str]]:
    """All (robot, task) pairs of an allocation, in table order (robots outer)."""
    return [(r, t) for r, row in allocation.items() for t in row]


def is_few(allocation: Mapping[str, Mapping[str, str]], robot: str, task: str) -> bool:
    """Whether (robot, task) is a few-shot target; KeyError naming the pair if unknown."""
    check_pairs(allocation, [(robot, task)])
    return allocation[robot][task] == FEW


def check_pairs(
    allocation: Mapping[str, Mapping[str, str]],
    pairs: Iterable[tuple[str, str]],
    source: str = "the allocation has",
) -> None:
    """Raise KeyError naming every pair that the allocation does not contain (``source`` says
    whose allocation it is, for the message)."""
    unknown = [pair_key(r, t) for r, t in pairs if t not in allocation.get(r, {})]
    if unknown:
        known = ", ".join(pair_key(r, t) for r, t in allocation_pairs(allocation))
        raise KeyError(f"unknown pair(s) {', '.join(unknown)}; {source}: {known}")


def select_pairs(
    spec: str,
    allocation: Mapping[str, Mapping[str, str]] | None = None,
    source: str = "the allocation has",
) -> list[tuple[str, str]]:
    """Pairs named by an ``--pairs`` value: ``all``, ``few``, ``full`` or ``robot:task,...``;
    KeyError for a pair outside ``allocation`` (checked before anything runs)."""
    allocation = validate_allocation(PAPER_ALLOCATION if allocation is None else allocation)
    every = allocation_pairs(allocation)
    word = spec.strip().lower()
    if word == "all":
        return every
    if word in (FEW, FULL):
        return [(r, t) for r, t in every if allocation[r][t] == word]
    pairs = [parse_pair_key(p) for p in spec.split(",") if p.strip()]
    if not pairs:
        raise ValueError("--pairs is empty: use all, few, full or robot:task,...")
    check_pairs(allocation, pairs, source)
    return list(dict.fromkeys(pairs))
