"""Evaluation metrics exactly as the paper defines them (§5.2 and Appendix C).

Per pair (e, tau): the success rate R(e, tau) over its rollouts, with a 95% Wilson score
interval. From the pair rates of an allocation (see ``protocol.py``):

    Global   = mean of R over all pairs S                      (paper eq. in §5.2)
    Transfer = mean of R over the Few pairs S_Few
    per robot e:  Global_e = mean over e's tasks, Transfer_e = mean over e's Few tasks
    Cross-Emb. Global / Transfer = macro average of Global_e / Transfer_e over robots

With the paper's balanced allocation (6 tasks and 2 Few tasks per robot) the overall
and Cross-Emb. numbers coincide; they differ when rows are unbalanced or pairs missing.
All rates here are in percent. The paper's criterion is ``success_once`` (the task was
solved at some step); ``success_at_end`` (solved at the last step) is reported too.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from statistics import NormalDist

from motif_rl.eval.protocol import (
    FEW,
    allocation_pairs,
    check_pairs,
    pair_key,
    parse_pair_key,
    validate_allocation,
)

METRICS = ("success_once", "success_at_end")  # which per-episode flag a rate counts


@dataclass(frozen=True)
class EpisodeOutcome:
    """One evaluation rollout of one (robot, task) pair."""

    # Robot name (motif_rl.embodiment), e.g. "panda".
    robot: str
    # Task name (motif_rl.envs.spec.list_tasks), e.g. "PushCube".
    task: str
    # Environment seed of the episode (motif_rl.seeds.eval_seed: disjoint from demo seeds).
    seed: int
    # The task's success flag was true at some step of the episode (the paper's criterion).
    success_once: bool
    # The success flag was true at the episode's last step.
    success_at_end: bool
    # Number of env steps taken.
    length: int
    # Sum of the env reward over the episode.
    episode_return: float

    def __post_init__(self) -> None:
        if self.length < 0:
            raise ValueError(
                f"episode length must be >= 0, got {self.length} ({self.pair}, seed {self.seed})"
            )
        if self.success_at_end and not self.success_once:
            raise ValueError(
                f"{self.pair} seed {self.seed}: success_at_end without success_once is impossible"
            )

    @property
    def pair(self) -> str:
        return pair_key(self.robot, self.task)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping) -> EpisodeOutcome:
        return cls(
            robot=str(d["robot"]),
            task=str(d["task"]),
            seed=int(d["seed"]),
            success_once=bool(d["success_once"]),
            success_at_end=bool(d["success_at_end"]),
            length=int(d["length"]),
            episode_return=float(d["episode_return"]),
        )


def wilson_interval(successes: float, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion, as fractions in [0, 1].

    ``successes`` may be fractional (``rate * n``), which aggregate intervals use.
    """
    if n <= 0:
        raise ValueError(f"a success rate needs at least one episode, got n={n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, n={n}], got {successes}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = successes / n
    denom = 1 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, center - half), min(1.0, center + half)


@dataclass(frozen=True)
class PairResult:
    """Success counts of one pair over its rollouts (rates and intervals derived, in %)."""

    # Robot name.
    robot: str
    # Task name.
    task: str
    # Whether the pair is a few-shot target in the run's allocation.
    few: bool
    # Number of rollouts (> 0).
    episodes: int
    # Rollouts with success_once / success_at_end.
    successes_once: int
    successes_at_end: int
    # Mean episode length (steps) and mean episode return.
    mean_length: float = float("nan")
    mean_return: float = float("nan")

    def __post_init__(self) -> None:
        if self.episodes <= 0:
            raise ValueError(
                f"{self.pair}: 0 episodes; evaluate at least one episode per pair (--episodes >= 1)"
            )
        for name in ("successes_once", "successes_at_end"):
            if not 0 <= getattr(self, name) <= self.episodes:
                raise ValueError(
                    f"{self.pair}: {name}={getattr(self, name)} outside [0, "
                    f"episodes={self.episodes}]"
                )

    @property
    def pair(self) -> str:
        return pair_key(self.robot, self.task)

    def rate(self, metric: str = "success_once") -> float:
        """Success rate in percent."""
        return 100.0 * self._count(metric) / self.episodes

    def interval(
        self, metric: str = "success_once", confidence: float = 0.95
    ) -> tuple[float, float]:
        """Wilson interval of the rate, in percent."""
        lo, hi = wilson_interval(self._count(metric), self.episodes, confidence)
        return 100.0 * lo, 100.0 * hi

    @property
    def success_once(self) -> float:
        return self.rate("success_once")

    @property
    def success_at_end(self) -> float:
        return self.rate("success_at_end")

    def _count(self, metric: str) -> int:
        if metric not in METRICS:
            raise ValueError(f"unknown metric {metric!r}; choose one of {METRICS}")
        return self.successes_once if metric == "success_once" else self.successes_at_end

    def to_dict(self) -> dict:
        """The ``pairs`` entry of results.json: the contract keys first, then extras."""
        return {
            "success_once": self.success_once,
            "success_at_end": self.success_at_end,
            "episodes": self.episodes,
            "few": self.few,
            "successes_once": self.successes_once,
            "successes_at_end": self.successes_at_end,
            "ci95_once": list(self.interval("success_once")),
            "ci95_at_end": list(self.interval("success_at_end")),
            "mean_length": _json_float(self.mean_length),
            "mean_return": _json_float(self.mean_return),
        }

    @classmethod
    def from_dict(cls, key: str, d: Mapping) -> PairResult:
        """Inverse of :meth:`to_dict`; counts are rebuilt from rates if absent."""
        robot, task = parse_pair_key(key)
        n = int(d["episodes"])
        once = d.get("successes_once", round(float(d["success_once"]) * n / 100))
        at_end = d.get("successes_at_end", round(float(d["success_at_end"]) * n / 100))
        return cls(
            robot=robot,
            task=task,
            few=bool(d["few"]),
            episodes=n,
            successes_once=int(once),
            successes_at_end=int(at_end),
            mean_length=_float_or_nan(d.get("mean_length")),
            mean_return=_float_or_nan(d.get("mean_return")),
        )


def summarize_pair(records: Iterable[EpisodeOutcome], few: bool) -> PairResult:
    """Count the rollouts of ONE pair into a :class:`PairResult`."""
    records = list(records)
    if not records:
        raise ValueError(
            "no episodes to summarise: a pair needs at least one rollout (--episodes >= 1)"
        )
    pairs = {r.pair for r in records}
    if len(pairs) != 1:
        raise ValueError(f"summarize_pair got episodes of several pairs: {sorted(pairs)}")
    seeds = [r.seed for r in records]
    if len(set(seeds)) != len(seeds):
        raise ValueError(
            f"{records[0].pair}: duplicate episode seeds "
            f"{sorted(s for s in set(seeds) if seeds.count(s) > 1)}"
        )
    n = len(records)
    return PairResult(
        robot=records[0].robot,
        task=records[0].task,
        few=few,
        episodes=n,
        successes_once=sum(r.success_once for r in records),
        successes_at_end=sum(r.success_at_end for r in records),
        mean_length=sum(r.length for r in records) / n,
        mean_return=sum(r.episode_return for r in records) / n,
    )


@dataclass(frozen=True)
class Aggregate:
    """The paper's aggregated metrics (percent); ``None`` where no pair contributes."""

    global_: float | None
    transfer: float | None
    cross_emb_global: float | None
    cross_emb_transfer: float | None
    # {robot: {"global": x, "transfer": y}}
    per_robot: dict[str, dict[str, float | None]] = field(default_factory=dict)
    # Pairs of the allocation with no rate (an incomplete evaluation), as "robot/Task".
    missing: tuple[str, ...] = ()

    @property
    def complete(self) -> bool:
        return not self.missing

    def to_dict(self) -> dict:
        """The top-level results.json keys (``global``, ``transfer``, ...)."""
        return {
            "global": self.global_,
            "transfer": self.transfer,
            "cross_emb_global": self.cross_emb_global,
            "cross_emb_transfer": self.cross_emb_transfer,
            "per_robot": {r: dict(v) for r, v in self.per_robot.items()},
        }


def aggregate(
    rates: Mapping[str, float] | Mapping[tuple[str, str], float],
    allocation: Mapping[str, Mapping[str, str]],
    require_complete: bool = True,
) -> Aggregate:
    """Global / Transfer / per-robot / Cross-Emb. metrics from per-pair rates (percent).

    ``rates`` is keyed by ``"robot/Task"`` or ``(robot, task)``. A pair outside the
    allocation (or marked ``"none"`` there) is an error. A pair of the allocation missing from
    ``rates`` is an error unless ``require_complete=False``; then every mean runs over the pairs
    present and the missing ones are listed in ``Aggregate.missing``.
    """
    allocation = validate_allocation(allocation)
    by_pair: dict[tuple[str, str], float] = {}
    for key, value in rates.items():
        pair = parse_pair_key(key) if isinstance(key, str) else (str(key[0]), str(key[1]))
        value = float(value)
        if not 0.0 <= value <= 100.0 or math.isnan(value):
            raise ValueError(
                f"{pair_key(*pair)}: success rate {value} is not a percentage in [0, 100]"
            )
        by_pair[pair] = value
    check_pairs(allocation, by_pair)
    missing = tuple(
        pair_key(r, t) for r, t in allocation_pairs(allocation) if (r, t) not in by_pair
    )
    if missing and require_complete:
        raise ValueError(
            f"results are missing pair(s) {', '.join(missing)}; evaluate them or pass "
            "require_complete=False"
        )
    if not by_pair:
        raise ValueError("no pair rates to aggregate")

    per_robot: dict[str, dict[str, float | None]] = {}
    for robot, row in allocation.items():
        all_r = [by_pair[(robot, t)] for t in row if (robot, t) in by_pair]
        few_r = [
            by_pair[(robot, t)] for t, kind in row.items() if kind == FEW and (robot, t) in by_pair
        ]
        if all_r:
            per_robot[robot] = {"global": _mean(all_r), "transfer": _mean(few_r)}
    few_pairs = [v for (r, t), v in by_pair.items() if allocation[r][t] == FEW]
    return Aggregate(
        global_=_mean(list(by_pair.values())),
        transfer=_mean(few_pairs),
        cross_emb_global=_mean(
            [v["global"] for v in per_robot.values() if v["global"] is not None]
        ),
        cross_emb_transfer=_mean(
            [v["transfer"] for v in per_robot.values() if v["transfer"] is not None]
        ),
        per_robot=per_robot,
        missing=missing,
    )


def aggregate_results(
    pairs: Iterable[PairResult],
    allocation,
    metric: str = "success_once",
    require_complete: bool = True,
) -> Aggregate:
    """:func:`aggregate` over the rates of :class:`PairResult` objects."""
    return aggregate({p.pair: p.rate(metric) for p in pairs}, allocation, require_complete)


def pooled_interval(
    pairs: Iterable[PairResult], metric: str = "success_once", confidence: float = 0.95
) -> tuple[float, float] | None:
    """A Wilson interval (percent) for the mean rate of ``pairs``.

    It treats all their rollouts as one pool of independent trials with the mean rate as
    the proportion: rollout noise only, not the spread across training seeds. ``None``
    for no pairs. (Used for the error bars of Global/Transfer in the plots.)
    """
    pairs = list(pairs)
    if not pairs:
        return None
    n = sum(p.episodes for p in pairs)
    mean = _mean([p.rate(metric) for p in pairs]) / 100.0
    lo, hi = wilson_interval(mean * n, n, confidence)
    return 100.0 * lo, 100.0 * hi


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _json_float(x: float) -> float | None:
    return None if x is None or math.isnan(x) else float(x)


def _float_or_nan(x) -> float:
    return float("nan") if x is None else float(x)
