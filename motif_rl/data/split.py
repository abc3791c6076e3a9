"""The interleaved few-shot protocol (paper Table 2a) as data: an allocation table + K.

Each (robot, task) pair is ``"few"`` (keeps its FIRST ``shots`` demos in file order - not
random), ``"full"`` (keeps the first ``full_demos``, 50 in the paper) or ``"none"``
(excluded, e.g. for zero-shot experiments). Validation episodes, when asked for, are the
episodes right *after* the kept ones in the file, so training data never shrinks.

>>> spec = SplitSpec(shots=5)               # paper table, K = 5
>>> spec.allocation["panda"]["PushCube"]
'few'
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

ALLOCATION_KINDS = ("few", "full", "none")
PAPER_TASKS = ("PushCube", "PlaceSphere", "PullCube", "LiftPegUpright", "PickCube", "StackCube")
PAPER_FEW = {
    "panda": ("PushCube", "PlaceSphere"),
    "xarm6": ("PullCube", "LiftPegUpright"),
    "widowxai": ("PickCube", "StackCube"),
}


def paper_allocation() -> dict[str, dict[str, str]]:
    """Paper Table 2a: each robot has two "few" tasks, the other four are "full"."""
    return {
        robot: {t: "few" if t in few else "full" for t in PAPER_TASKS}
        for robot, few in PAPER_FEW.items()
    }


@dataclass
class SplitSpec:
    """Which demos of which pair a run trains on."""

    # robot -> task -> "few" | "full" | "none" (paper Table 2a by default).
    allocation: dict[str, dict[str, str]] = field(default_factory=paper_allocation)
    # K: a "few" pair keeps its first K demonstrations (paper: K in {1, 3, 5, 10, 50}).
    shots: int = 5
    # A "full" pair keeps up to this many demonstrations (its first ones).
    full_demos: int = 50
    # Validation: ceil(fraction * kept) episodes after the kept ones, where the file has them.
    val_fraction: float = 0.0

    def __post_init__(self):
        if not isinstance(self.shots, int) or self.shots < 1:
            raise ValueError(f"data.shots (K) must be an integer >= 1, got {self.shots!r}")
        if not isinstance(self.full_demos, int) or self.full_demos < 1:
            raise ValueError(f"data.full_demos must be an integer >= 1, got {self.full_demos!r}")
        if not 0.0 <= self.val_fraction < 1.0:
            raise ValueError(f"data.val_fraction must be in [0, 1), got {self.val_fraction}")
        if not isinstance(self.allocation, dict) or not self.allocation:
            raise ValueError("data.allocation is empty: give robot -> task -> 'few'|'full'|'none'")
        for robot, row in self.allocation.items():
            if not isinstance(row, dict) or not row:
                raise ValueError(
                    f"data.allocation.{robot} must map task names to 'few'|'full'|'none'"
                )
            for task, kind in row.items():
                if kind not in ALLOCATION_KINDS:
                    raise ValueError(
                        f"data.allocation.{robot}.{task} must be one of {ALLOCATION_KINDS}, got "
                        f"{kind!r}"
                    )

    def kind(self, robot: str, task: str) -> str:
        return self.allocation.get(robot, {}).get(task, "none")

    def wanted(self, robot: str, task: str) -> int:
        """Number of training demos the pair should keep (0 for "none")."""
        return {"few": self.shots, "full": self.full_demos, "none": 0}[self.kind(robot, task)]


@dataclass(frozen=True)
class PairSelection:
    """The chosen episodes of one pair (positions in file order)."""

    robot: str
    task: str
    kind: str  # "few" | "full" | "all" (no split given)
    available: int  # episodes in the file
    train: tuple[int, ...]  # file positions of the training episodes (always 0..n-1)
    val: tuple[int, ...]  # file positions of the validation episodes
    train_episode_ids: tuple[int, ...]  # ManiSkill episode ids (h5 group traj_<id>)
    train_seeds: tuple[int, ...]
    source: str  # the h5 file


@dataclass(frozen=True)
class SplitSelection:
    """What a run trains on; :meth:`to_manifest` goes into the run's manifest."""

    spec: SplitSpec | None
    pairs: dict[str, PairSelection]  # "robot/Task" -> selection, table order

    def to_manifest(self) -> dict:
        return {
            "split": asdict(self.spec) if self.spec is not None else None,
            "pairs": {
                name: {
                    "kind": p.kind,
                    "available": p.available,
                    "train_positions": list(p.train),
                    "train_episode_ids": list(p.train_episode_ids),
                    "train_seeds": list(p.train_seeds),
                    "val_positions": list(p.val),
                    "source": p.source,
                }
                for name, p in self.pairs.items()
            },
        }

    @property
    def few_pairs(self) -> list[str]:
        return [n for n, p in self.pairs.items() if p.kind == "few"]


def select_episodes(pair_files: list, spec: SplitSpec | None) -> SplitSelection:
    """Apply ``spec`` to the pairs found on disk (a list of
    :class:`~motif_rl.data.trajectory_file.PairFile`).

    Raises ValueError naming the pair for: a "few"/"full" pair without a file, a "few" pair
    with zero demos, K larger than the available demos.
    """
    by_name = {}
    for pf in pair_files:
        if pf.pair in by_name:
            raise ValueError(
                f"pair {pf.pair} appears twice: {by_name[pf.pair].h5_path} and {pf.h5_path}"
            )
        by_name[pf.pair] = pf
    if spec is not None:
        for robot, row in spec.allocation.items():
            for task, kind in row.items():
                name = f"{robot}/{task}"
                if kind == "none":
                    continue
                if name not in by_name or not by_name[name].episodes:
                    which = "Few pair" if kind == "few" else "Full pair"
                    raise ValueError(
                        f"{which} {name} has zero demos in the dataset (no {robot}/{task}.h5 or an "
                        "empty one); generate them (`motif-rl demos generate`) or set "
                        f"data.allocation.{robot}.{task}=none"
                    )
    pairs = {}
    for name, pf in sorted(by_name.items(), key=lambda kv: _table_order(kv[1].robot, kv[1].task)):
        available = len(pf.episodes)
        if spec is None:
            kind, n = "all", available
        else:
            kind = spec.kind(pf.robot, pf.task)
            if kind == "none":
                continue
            n = spec.wanted(pf.robot, pf.task)
            if kind == "few" and n > available:
                raise ValueError(
                    f"Few pair {name}: K={n} demos requested but {pf.h5_path} holds only "
                    f"{available}; lower data.shots or generate more demos"
                )
            if kind == "full" and n > available:
                print(
                    f"[data] warning: Full pair {name}: {available} of data.full_demos={n} demos "
                    f"in {pf.h5_path}; training on {available} (generate more or lower "
                    "data.full_demos)",
                    flush=True,
                )
            n = min(n, available)
        n_val = 0 if spec is None else min(math.ceil(spec.val_fraction * n), available - n)
        train = tuple(range(n))
        pairs[name] = PairSelection(
            robot=pf.robot,
            task=pf.task,
            kind=kind,
            available=available,
            train=train,
            val=tuple(range(n, n + n_val)),
            train_episode_ids=tuple(pf.episodes[i].episode_id for i in train),
            train_seeds=tuple(pf.episodes[i].seed for i in train),
            source=str(pf.h5_path),
        )
    if not pairs:
        raise ValueError(
            "the split selects no episodes: check data.allocation against the pairs in the dataset"
        )
    return SplitSelection(spec=spec, pairs=pairs)


def _table_order(robot: str, task: str) -> tuple:
    from motif_rl.embodiment import list_embodiments
    from motif_rl.envs.spec import list_tasks

    robots, tasks = list_embodiments(), list_tasks()
    return (
        robots.index(robot) if robot in robots else len(robots),
        robot,
        tasks.index(task) if task in tasks else len(tasks),
        task,
    )
