"""The metric arithmetic reproduces the aggregates printed in the paper (Appendix C, Tables 1, 3,
9-13)."""

import pytest
from eval_paper_tables import APPENDIX, MAIN_TABLE, NO_MOTIF_TRANSFER, ROBOTS, TASKS, block_rates

from motif_rl.eval.metrics import aggregate
from motif_rl.eval.protocol import PAPER_ALLOCATION

BLOCKS = [(m, k) for m, ks in APPENDIX.items() for k in ks]
# Table 13, MOTIF 50-shot prints Panda PushCube = 100.00 but aggregates (77.33, 85.00,
# 66.67, 71.67) that need 98.00, the value of the otherwise identical "only stage3" block.
TYPO = ("motif", 50)


def r2(x):
    return round(x + 1e-9, 2)


def test_paper_allocation_matches_the_yellow_cells_of_every_table():
    for method, k in BLOCKS:
        few = APPENDIX[method][k]["few"]
        for robot in ROBOTS:
            assert [TASKS[i] for i in few[robot]] == [
                t for t, v in PAPER_ALLOCATION[robot].items() if v == "few"
            ], (method, k, robot)
    assert list(PAPER_ALLOCATION) == list(ROBOTS)
    assert all(tuple(row) == TASKS for row in PAPER_ALLOCATION.values())


def test_motif_5_shot_global_and_transfer_from_table_13():
    agg = aggregate(block_rates("motif", 5), PAPER_ALLOCATION)
    assert r2(agg.global_) == 60.44
    assert r2(agg.transfer) == 54.33
    assert r2(agg.cross_emb_global) == 60.44 and r2(agg.cross_emb_transfer) == 54.33
    assert {r: (r2(v["global"]), r2(v["transfer"])) for r, v in agg.per_robot.items()} == {
        "panda": (68.67, 70.00),
        "xarm6": (70.33, 46.00),
        "widowxai": (42.33, 47.00),
    }


@pytest.mark.parametrize("method,shots", [b for b in BLOCKS if b != TYPO])
def test_every_appendix_block_reproduces_its_printed_aggregates(method, shots):
    block = APPENDIX[method][shots]
    agg = aggregate(block_rates(method, shots), PAPER_ALLOCATION)
    for robot in ROBOTS:
        assert r2(agg.per_robot[robot]["global"]) == block["global"][robot]
        assert r2(agg.per_robot[robot]["transfer"]) == block["transfer"][robot]
    assert r2(agg.cross_emb_global) == block["cross_emb_global"]
    assert r2(agg.cross_emb_transfer) == block["cross_emb_transfer"]
    # Balanced allocation: overall means over 18 / 6 pairs equal the macro averages.
    assert r2(agg.global_) == block["cross_emb_global"]
    assert r2(agg.transfer) == block["cross_emb_transfer"]


@pytest.mark.parametrize(
    "method,shots", [(m, k) for m, ks in MAIN_TABLE.items() for k in ks if (m, k) != TYPO]
)
def test_main_table_1_matches_the_appendix_per_pair_values(method, shots):
    agg = aggregate(block_rates(method, shots), PAPER_ALLOCATION)
    assert (r2(agg.transfer), r2(agg.global_)) == MAIN_TABLE[method][shots]


def test_ablation_table_3_is_the_only_stage3_block():
    for k, transfer in NO_MOTIF_TRANSFER.items():
        assert (
            r2(aggregate(block_rates("motif_only_stage3", k), PAPER_ALLOCATION).transfer)
            == transfer
        )


def test_motif_50_shot_printed_cell_is_inconsistent_with_its_aggregates():
    rates = block_rates("motif", 50)
    printed = aggregate(rates, PAPER_ALLOCATION)
    assert (r2(printed.global_), r2(printed.transfer)) == (66.78, 72.00)  # != printed 66.67 / 71.67
    fixed = aggregate({**rates, "panda/PushCube": 98.0}, PAPER_ALLOCATION)
    block = APPENDIX["motif"][50]
    assert r2(fixed.per_robot["panda"]["global"]) == block["global"]["panda"]
    assert r2(fixed.per_robot["panda"]["transfer"]) == block["transfer"]["panda"]
    assert (r2(fixed.cross_emb_global), r2(fixed.cross_emb_transfer)) == (
        block["cross_emb_global"],
        block["cross_emb_transfer"],
    )
    # Table 1 prints (75.00, 66.00) for MOTIF 50-shot, matching neither.
    assert MAIN_TABLE["motif"][50] != (r2(fixed.transfer), r2(fixed.global_))
