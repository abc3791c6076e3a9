"""results.json / results.csv: build, write, read back; bad files give errors naming the file."""

import csv
import io
import json

import pytest
from eval_paper_tables import paper_pairs

from motif_rl.eval.metrics import EpisodeOutcome, PairResult
from motif_rl.eval.protocol import PAPER_ALLOCATION
from motif_rl.eval.results import (
    REQUIRED_KEYS,
    ResultsError,
    build_results,
    episode_outcomes,
    load_results,
    pair_results,
    write_results,
)


def test_contract_keys_and_paper_numbers():
    res = build_results(paper_pairs(), PAPER_ALLOCATION, metadata={"method": "motif", "shots": 5})
    assert all(k in res for k in REQUIRED_KEYS)
    assert round(res["global"], 2) == 60.44 and round(res["transfer"], 2) == 54.33
    assert set(res["per_robot"]) == {"panda", "xarm6", "widowxai"}
    assert set(res["per_robot"]["panda"]) >= {"global", "transfer"}
    pair = res["pairs"]["panda/PushCube"]
    assert (
        pair["success_once"] == 96.0
        and pair["success_at_end"] == 48.0
        and pair["episodes"] == 50
        and pair["few"] is True
    )
    assert res["pairs"]["panda/PullCube"]["few"] is False
    assert len(res["pairs"]) == 18 and res["complete"] is True and res["missing_pairs"] == []
    lo, hi = res["intervals"]["transfer"]
    assert lo < res["transfer"] < hi


def test_round_trip(tmp_path):
    eps = [
        EpisodeOutcome("panda", "PushCube", 1_000_000 + i, i < 3, i < 2, 50 + i, 0.5 * i)
        for i in range(5)
    ]
    res = build_results(paper_pairs(), PAPER_ALLOCATION, metadata={"method": "motif"}, episodes=eps)
    json_path, csv_path = write_results(tmp_path, res)
    back = load_results(tmp_path)
    assert back == json.loads(json.dumps(res))
    assert pair_results(back) == paper_pairs()
    assert episode_outcomes(back) == eps
    rows = list(csv.DictReader(io.StringIO(csv_path.read_text())))
    pair_rows = [r for r in rows if r["scope"] == "pair"]
    assert len(pair_rows) == 18 and pair_rows[0]["name"] == "panda/PushCube"
    assert (
        float(pair_rows[0]["success_once"]) == 96.0
        and float(pair_rows[0]["success_once_lo"]) < 96.0
    )
    overall = {r["name"]: float(r["success_once"]) for r in rows if r["scope"] == "overall"}
    assert round(overall["global"], 2) == 60.44 and round(overall["cross_emb_transfer"], 2) == 54.33
    assert not list(tmp_path.glob(".*tmp"))  # no temp files left behind


def test_partial_results_are_marked_incomplete():
    res = build_results(paper_pairs()[:4], PAPER_ALLOCATION)
    assert res["complete"] is False and len(res["missing_pairs"]) == 14
    assert res["global"] == pytest.approx((96 + 44 + 90 + 28) / 4)
    with pytest.raises(ValueError, match="missing pair"):
        build_results(paper_pairs()[:4], PAPER_ALLOCATION, require_complete=True)


def test_bad_inputs_to_build():
    pairs = paper_pairs()
    with pytest.raises(KeyError, match="ur5/PushCube"):
        build_results([*pairs, PairResult("ur5", "PushCube", False, 5, 1, 1)], PAPER_ALLOCATION)
    with pytest.raises(ValueError, match="twice"):
        build_results([*pairs, pairs[0]], PAPER_ALLOCATION)
    wrong = PairResult("panda", "PullCube", True, 5, 1, 1)
    with pytest.raises(ValueError, match="disagrees with the allocation"):
        build_results([wrong], PAPER_ALLOCATION)
    with pytest.raises(ValueError, match="no evaluated pairs"):
        build_results([], PAPER_ALLOCATION)
    with pytest.raises(ValueError, match="'few', 'full' or 'none'"):
        build_results(pairs, {"panda": {"PushCube": "some"}})


@pytest.mark.parametrize(
    "content,message",
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "JSON object"),
        ('{"global": 1}', "missing key"),
    ],
)
def test_malformed_results_file_names_the_file(tmp_path, content, message):
    path = tmp_path / "results.json"
    path.write_text(content)
    with pytest.raises(ResultsError, match=message) as info:
        load_results(path)
    assert str(path) in str(info.value)


def test_ill_typed_fields_are_rejected(tmp_path):
    res = build_results(paper_pairs(), PAPER_ALLOCATION)
    for mutate, message in [
        (lambda r: r.update(transfer=140.0), "'transfer' must be a percentage"),
        (
            lambda r: r["pairs"]["panda/PushCube"].update(episodes=0),
            "episodes must be a positive integer",
        ),
        (lambda r: r["pairs"]["panda/PushCube"].pop("few"), "lacks few"),
        (lambda r: r["per_robot"]["panda"].pop("transfer"), "per_robot"),
    ]:
        bad = json.loads(json.dumps(res))
        mutate(bad)
        (tmp_path / "results.json").write_text(json.dumps(bad))
        with pytest.raises(ResultsError, match=message):
            load_results(tmp_path / "results.json")
    with pytest.raises(ResultsError, match="no such results file"):
        load_results(tmp_path / "nowhere")


def test_write_refuses_bad_results_and_keeps_the_old_file(tmp_path):
    good = build_results(paper_pairs(), PAPER_ALLOCATION)
    write_results(tmp_path, good)
    before = (tmp_path / "results.json").read_text()
    with pytest.raises(ResultsError):
        write_results(tmp_path, {**good, "global": float("nan")})
    assert (tmp_path / "results.json").read_text() == before
