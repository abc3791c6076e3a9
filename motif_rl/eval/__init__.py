"""Evaluation: the paper's metrics, results files, tables, plots and resumable output.

- ``protocol``: the Few/Full allocation (paper Table 2a) and ``"robot/Task"`` pair names
- ``metrics``: episode outcomes, per-pair success with Wilson intervals, Global/Transfer
- ``results``: results.json / results.csv (atomic writes, checked reads)
- ``resume``: per-pair output files so a partial evaluation can resume
- ``tables``, ``plots``, ``report``: markdown tables, PNG plots, multi-run comparison
- ``cli``: ``motif-rl eval`` and ``motif-rl report``
"""

from motif_rl.eval.metrics import (
    Aggregate,
    EpisodeOutcome,
    PairResult,
    aggregate,
    aggregate_results,
    pooled_interval,
    summarize_pair,
    wilson_interval,
)
from motif_rl.eval.protocol import (
    FEW,
    FULL,
    PAPER_ALLOCATION,
    pair_key,
    parse_pair_key,
    select_pairs,
)

__all__ = [
    "FEW",
    "FULL",
    "PAPER_ALLOCATION",
    "Aggregate",
    "EpisodeOutcome",
    "PairResult",
    "aggregate",
    "aggregate_results",
    "pair_key",
    "parse_pair_key",
    "pooled_interval",
    "select_pairs",
    "summarize_pair",
    "wilson_interval",
]
