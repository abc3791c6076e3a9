"""The interleaved split: first K in file order, allocation from config, errors naming the pair."""

import pytest

from motif_rl.data.split import SplitSpec, paper_allocation, select_episodes
from motif_rl.data.trajectory_file import find_pair_files, read_pair_file


@pytest.fixture(scope="module")
def pair_files(syn_dir):
    return [read_pair_file(p) for p in find_pair_files(syn_dir)]


def test_paper_table():
    alloc = paper_allocation()
    few = sorted(f"{r}/{t}" for r, row in alloc.items() for t, k in row.items() if k == "few")
    assert few == sorted(
        [
            "panda/PushCube",
            "panda/PlaceSphere",
            "xarm6/PullCube",
            "xarm6/LiftPegUpright",
            "widowxai/PickCube",
            "widowxai/StackCube",
        ]
    )
    assert sum(k == "full" for row in alloc.values() for k in row.values()) == 12


def test_few_keeps_first_k_in_file_order(pair_files):
    alloc = {
        "panda": {"PushCube": "few", "PickCube": "full"},
        "xarm6": {"PushCube": "full", "PickCube": "few"},
    }
    sel = select_episodes(pair_files, SplitSpec(allocation=alloc, shots=2, full_demos=5))
    assert set(sel.pairs) == {
        "panda/PushCube",
        "panda/PickCube",
        "xarm6/PushCube",
        "xarm6/PickCube",
    }  # widowxai not allocated
    assert sel.pairs["panda/PushCube"].train == (0, 1)
    assert sel.pairs["xarm6/PickCube"].train == (0, 1)
    assert sel.pairs["panda/PickCube"].train == (0, 1, 2, 3, 4)
    assert sel.pairs["panda/PushCube"].train_seeds == (
        0,
        1,
    )  # the synthetic seeds are demo_seed(0, k) = k
    assert sel.few_pairs == ["panda/PushCube", "xarm6/PickCube"]
    # Deterministic: the same spec selects the same episodes again (no randomness).
    again = select_episodes(pair_files, SplitSpec(allocation=alloc, shots=2, full_demos=5))
    assert again.to_manifest() == sel.to_manifest()


def test_any_k_and_full_capped_by_available(pair_files):
    alloc = {"panda": {"PushCube": "few", "PickCube": "full"}}
    for k in (1, 3, 6):
        sel = select_episodes(pair_files, SplitSpec(allocation=alloc, shots=k))
        assert sel.pairs["panda/PushCube"].train == tuple(range(k))
        assert sel.pairs["panda/PickCube"].train == tuple(range(6))  # 50 asked, 6 available


def test_validation_after_the_kept_episodes(pair_files):
    sel = select_episodes(
        pair_files,
        SplitSpec(
            allocation={"panda": {"PushCube": "few", "PickCube": "full"}},
            shots=2,
            full_demos=4,
            val_fraction=0.5,
        ),
    )
    assert sel.pairs["panda/PushCube"].val == (2,)
    assert sel.pairs["panda/PickCube"].val == (4, 5)


def test_manifest_lists_the_chosen_episodes(pair_files):
    m = select_episodes(
        pair_files, SplitSpec(allocation={"xarm6": {"PushCube": "few"}}, shots=3)
    ).to_manifest()
    assert m["split"]["shots"] == 3
    assert m["pairs"]["xarm6/PushCube"]["train_episode_ids"] == [0, 1, 2]
    assert m["pairs"]["xarm6/PushCube"]["kind"] == "few"


def test_k_larger_than_available_names_the_pair(pair_files):
    with pytest.raises(ValueError, match=r"Few pair widowxai/PickCube: K=7"):
        select_episodes(
            pair_files, SplitSpec(allocation={"widowxai": {"PickCube": "few"}}, shots=7)
        )


def test_few_pair_with_zero_demos_names_the_pair(pair_files):
    with pytest.raises(ValueError, match=r"Few pair panda/StackCube has zero demos"):
        select_episodes(
            pair_files,
            SplitSpec(allocation={"panda": {"StackCube": "few", "PushCube": "full"}}, shots=1),
        )


def test_bad_spec_values():
    with pytest.raises(ValueError, match="shots"):
        SplitSpec(shots=0)
    with pytest.raises(ValueError, match="allocation.panda.PushCube"):
        SplitSpec(allocation={"panda": {"PushCube": "some"}})


def test_errors_name_the_data_keys_users_write():
    for bad, key in (
        (dict(shots=0), "data.shots"),
        (dict(full_demos=0), "data.full_demos"),
        (dict(val_fraction=1.5), "data.val_fraction"),
        (dict(allocation={"panda": {"PushCube": "some"}}), "data.allocation.panda.PushCube"),
    ):
        with pytest.raises(ValueError, match=key.replace(".", r"\.")) as err:
            SplitSpec(**bad)
        assert "split." not in str(err.value)


def test_a_full_pair_short_of_full_demos_is_said_with_the_counts(pair_files, capsys):
    alloc = {"panda": {"PushCube": "full"}}
    sel = select_episodes(pair_files, SplitSpec(allocation=alloc, full_demos=50))
    assert len(sel.pairs["panda/PushCube"].train) == 6
    out = capsys.readouterr().out
    assert "panda/PushCube" in out and "6 of data.full_demos=50" in out


def test_no_validation_episodes_says_the_demos_are_all_kept(syn_dir, tmp_path):
    from motif_rl.data.buffer import load_demonstrations

    spec = SplitSpec(allocation={"panda": {"PushCube": "full"}}, full_demos=6, val_fraction=0.1)
    with pytest.raises(ValueError, match="all\\s+kept for training") as err:
        load_demonstrations(syn_dir, spec, subset="val", cache_root=tmp_path, progress=False)
    assert "panda/PushCube: 6 kept of 6" in str(err.value)
