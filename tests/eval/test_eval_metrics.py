"""Metrics beyond the paper's balanced case: unbalanced allocations, partial results, bad input,
Wilson intervals."""

import math

import pytest
from scipy.stats import binomtest

from motif_rl.data.split import SplitSpec
from motif_rl.eval.metrics import (
    EpisodeOutcome,
    PairResult,
    aggregate,
    aggregate_results,
    pooled_interval,
    summarize_pair,
    wilson_interval,
)
from motif_rl.eval.protocol import (
    PAPER_ALLOCATION,
    allocation_from_manifest,
    parse_pair_key,
    select_pairs,
)

UNBALANCED = {"a": {"T1": "few", "T2": "full", "T3": "full"}, "b": {"T1": "full", "T2": "few"}}


def ep(robot="panda", task="PushCube", seed=0, once=True, end=True, length=10, ret=1.0):
    return EpisodeOutcome(robot, task, seed, once, end, length, ret)


def test_unbalanced_allocation_separates_overall_from_cross_embodiment_means():
    rates = {"a/T1": 90, "a/T2": 30, "a/T3": 0, "b/T1": 60, "b/T2": 20}
    agg = aggregate(rates, UNBALANCED)
    assert agg.global_ == pytest.approx(200 / 5)  # 40: over the 5 pairs
    assert agg.per_robot["a"]["global"] == pytest.approx(40.0)
    assert agg.per_robot["b"]["global"] == pytest.approx(40.0)
    assert agg.transfer == pytest.approx((90 + 20) / 2)
    assert agg.cross_emb_global == pytest.approx(40.0)
    rates["b/T1"] = 100  # b's mean moves by 20, the overall mean by 8
    agg = aggregate(rates, UNBALANCED)
    assert agg.global_ == pytest.approx(48.0) and agg.cross_emb_global == pytest.approx(50.0)


def test_robot_without_few_tasks_has_no_transfer_and_is_left_out_of_cross_emb_transfer():
    alloc = {"a": {"T1": "few", "T2": "full"}, "b": {"T1": "full", "T2": "full"}}
    agg = aggregate({"a/T1": 40, "a/T2": 80, "b/T1": 0, "b/T2": 100}, alloc)
    assert agg.per_robot["b"]["transfer"] is None
    assert agg.cross_emb_transfer == pytest.approx(40.0) and agg.transfer == pytest.approx(40.0)


def test_incomplete_results_are_refused_unless_asked_and_then_listed():
    rates = {"panda/PushCube": 50.0, "xarm6/PullCube": 10.0}
    with pytest.raises(ValueError, match="missing pair"):
        aggregate(rates, PAPER_ALLOCATION)
    agg = aggregate(rates, PAPER_ALLOCATION, require_complete=False)
    assert not agg.complete and len(agg.missing) == 16 and "panda/PlaceSphere" in agg.missing
    assert agg.global_ == pytest.approx(30.0) and agg.cross_emb_global == pytest.approx(30.0)
    assert set(agg.per_robot) == {"panda", "xarm6"}


def test_unknown_pairs_and_bad_rates_are_named():
    full = {f"{r}/{t}": 50.0 for r, row in PAPER_ALLOCATION.items() for t in row}
    with pytest.raises(KeyError, match="ur5/PushCube"):
        aggregate({**full, "ur5/PushCube": 1.0}, PAPER_ALLOCATION)
    with pytest.raises(ValueError, match="panda/PushCube"):
        aggregate({**full, "panda/PushCube": 150.0}, PAPER_ALLOCATION)
    with pytest.raises(ValueError, match="robot/Task"):
        aggregate({"pandaPushCube": 1.0}, PAPER_ALLOCATION)


def test_select_pairs():
    assert len(select_pairs("all")) == 18
    assert select_pairs("few") == [
        ("panda", "PushCube"),
        ("panda", "PlaceSphere"),
        ("xarm6", "PullCube"),
        ("xarm6", "LiftPegUpright"),
        ("widowxai", "PickCube"),
        ("widowxai", "StackCube"),
    ]
    assert len(select_pairs("full")) == 12
    assert select_pairs("panda:PickCube,xarm6/StackCube") == [
        ("panda", "PickCube"),
        ("xarm6", "StackCube"),
    ]
    with pytest.raises(KeyError, match="panda:Juggle|panda/Juggle"):
        select_pairs("panda:Juggle")
    assert parse_pair_key("widowxai/StackCube") == ("widowxai", "StackCube")


@pytest.mark.parametrize(
    "k,n", [(0, 50), (1, 50), (25, 50), (48, 50), (50, 50), (3, 7), (0, 1), (1, 1)]
)
def test_wilson_matches_scipy(k, n):
    ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(ref.low, abs=1e-12) and hi == pytest.approx(ref.high, abs=1e-12)


def test_wilson_closed_forms_and_known_values():
    z2 = 1.959963984540054**2
    assert wilson_interval(0, 50) == (0.0, pytest.approx(z2 / (50 + z2)))  # 0.07135
    assert wilson_interval(50, 50)[0] == pytest.approx(50 / (50 + z2))  # 0.92865
    lo, hi = wilson_interval(25, 50)
    assert (round(lo, 4), round(hi, 4)) == (0.3664, 0.6336)
    assert wilson_interval(25, 50, 0.90)[1] < hi
    for bad in [(1, 0), (-1, 5), (6, 5)]:
        with pytest.raises(ValueError):
            wilson_interval(*bad)


def test_summarize_pair_counts_and_means():
    eps = [
        ep(seed=i, once=i % 2 == 0, end=i % 4 == 0, length=10 + i, ret=float(i)) for i in range(8)
    ]
    p = summarize_pair(eps, few=True)
    assert (p.episodes, p.successes_once, p.successes_at_end) == (8, 4, 2)
    assert p.success_once == 50.0 and p.success_at_end == 25.0
    assert p.mean_length == pytest.approx(13.5) and p.mean_return == pytest.approx(3.5)
    lo, hi = p.interval("success_once")
    assert lo < 50 < hi and (lo, hi) == pytest.approx(tuple(100 * x for x in wilson_interval(4, 8)))
    assert PairResult.from_dict(p.pair, p.to_dict()) == p


def test_bad_episode_input():
    with pytest.raises(ValueError, match="at least one"):
        summarize_pair([], few=False)
    with pytest.raises(ValueError, match="0 episodes"):
        PairResult("panda", "PushCube", False, 0, 0, 0)
    with pytest.raises(ValueError, match="several pairs"):
        summarize_pair([ep(seed=0), ep(task="PickCube", seed=1)], few=False)
    with pytest.raises(ValueError, match="duplicate episode seeds"):
        summarize_pair([ep(seed=3), ep(seed=3)], few=False)
    with pytest.raises(ValueError, match="success_at_end without success_once"):
        ep(once=False, end=True)


def test_pooled_interval_brackets_the_mean():
    pairs = [
        PairResult("panda", "PushCube", True, 50, 48, 40),
        PairResult("panda", "PlaceSphere", True, 50, 22, 20),
    ]
    lo, hi = pooled_interval(pairs)
    assert lo < 70.0 < hi
    assert (lo, hi) == pytest.approx(tuple(100 * x for x in wilson_interval(70, 100)))
    assert pooled_interval([]) is None
    agg = aggregate_results(
        pairs, {"panda": {"PushCube": "few", "PlaceSphere": "few"}}, "success_at_end"
    )
    assert agg.transfer == pytest.approx(60.0) and not math.isnan(agg.global_)


def test_none_pairs_leave_the_evaluation_set():
    alloc = {"a": {"T1": "few", "T2": "none"}, "b": {"T1": "Full", "T2": "none"}}
    agg = aggregate({"a/T1": 10, "b/T1": 30}, alloc)
    assert (
        agg.global_ == pytest.approx(20.0) and agg.transfer == pytest.approx(10.0) and agg.complete
    )
    with pytest.raises(KeyError, match="a/T2"):
        aggregate({"a/T1": 10, "b/T1": 30, "a/T2": 5}, alloc)
    assert select_pairs("all", alloc) == [("a", "T1"), ("b", "T1")]


def test_allocation_comes_from_the_data_split_and_the_run_manifest():
    spec = SplitSpec(shots=3)
    assert PAPER_ALLOCATION == spec.allocation
    manifest = {
        "split": {
            "allocation": {**spec.allocation, "widowxai": {"PickCube": "few", "StackCube": "none"}},
            "shots": 3,
        }
    }
    alloc = allocation_from_manifest(manifest)
    assert alloc["widowxai"] == {"PickCube": "few"} and alloc["panda"] == PAPER_ALLOCATION["panda"]
    assert allocation_from_manifest({"split": None}) is None
