import pytest

from motif_rl.seeds import EVAL_SEED_OFFSET, demo_seed, eval_seed, is_eval_seed


def test_demo_and_eval_seeds_never_overlap():
    demos = {demo_seed(0, i) for i in range(1000)}
    evals = {eval_seed(0, i) for i in range(1000)}
    assert not demos & evals
    assert all(is_eval_seed(s) for s in evals) and not any(is_eval_seed(s) for s in demos)


def test_demo_seed_outside_range_is_rejected():
    with pytest.raises(ValueError, match="smaller --seed"):
        demo_seed(EVAL_SEED_OFFSET - 1, 1)
