"""Single-run report files and ``motif-rl report`` merging fake run dirs."""

import csv
import io
import json

import matplotlib.image as mpimg
import pytest
from eval_paper_tables import paper_pairs

from motif_rl.cli import main
from motif_rl.eval.protocol import PAPER_ALLOCATION
from motif_rl.eval.report import load_run, write_run_report
from motif_rl.eval.results import build_results

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def make_run(folder, method, shots, metadata=True, pairs=None):
    meta = {"method": method, "shots": shots} if metadata else {}
    res = build_results(pairs or paper_pairs(method, shots), PAPER_ALLOCATION, metadata=meta)
    write_run_report(folder, res)
    if not metadata:
        (folder / "manifest.json").write_text(json.dumps({"method": method, "shots": shots}))
    return folder


def assert_png(path):
    assert path.read_bytes()[:8] == PNG_MAGIC
    h, w = mpimg.imread(path).shape[:2]
    assert h > 100 and w > 100


def test_single_run_report_files(tmp_path):
    make_run(tmp_path, "motif", 5)
    assert {p.name for p in tmp_path.iterdir()} == {
        "results.json",
        "results.csv",
        "results.md",
        "pairs.png",
    }
    md = (tmp_path / "results.md").read_text()
    # The Table 13 5-shot block: Few cells bold, per-robot Global/Transfer, Cross-Emb. on the
    # first row.
    assert (
        "| motif | 5 | Panda | **96.00** | **44.00** | 90.00 | 28.00 | 84.00 | 70.00 | 68.67 | "
        "60.44 | 70.00 | 54.33 |" in md
    )
    assert (
        "|  |  | WidowX AI | 60.00 | 46.00 | 32.00 | 22.00 | **88.00** | **6.00** | 42.33 |  | "
        "47.00 |  |" in md
    )
    assert "panda/PushCube | Few | 50 | 96.00 [86.5, 98.9]" in md
    assert_png(tmp_path / "pairs.png")


def test_report_merges_methods_and_shot_counts(tmp_path, capsys):
    runs = [
        make_run(tmp_path / "motif-k5", "motif", 5),
        make_run(tmp_path / "motif-k1", "motif", 1),
        make_run(
            tmp_path / "dp-k5", "diffusion_policy", 5, metadata=False
        ),  # identity from manifest.json
    ]
    out = tmp_path / "report"
    assert main(["report", *map(str, runs), "--out", str(out)]) == 0
    assert "[report] wrote" in capsys.readouterr().out
    md = (out / "comparison.md").read_text()
    assert "| Method | 1-Shot Transfer | 1-Shot Global | 5-Shot Transfer | 5-Shot Global |" in md
    assert "| diffusion_policy | – | – | 29.33 | 30.44 |" in md
    assert "| motif | 36.00 | 55.78 | 54.33 | 60.44 |" in md
    rows = list(csv.DictReader(io.StringIO((out / "comparison.csv").read_text())))
    got = {(r["method"], r["shots"], r["metric"]): round(float(r["success_once"]), 2) for r in rows}
    assert (
        got[("motif", "5", "global")] == 60.44
        and got[("diffusion_policy", "5", "transfer")] == 29.33
    )
    assert got[("motif", "1", "cross_emb_transfer")] == 36.00
    data = json.loads((out / "comparison.json").read_text())
    assert [(r["method"], r["shots"]) for r in data["runs"]] == [
        ("diffusion_policy", 5),
        ("motif", 1),
        ("motif", 5),
    ]
    for name in ("success_vs_k.png", "pairs_K1.png", "pairs_K5.png"):
        assert_png(out / name)


def test_same_method_and_shots_are_told_apart_by_folder(tmp_path):
    a = make_run(tmp_path / "seed0", "motif", 5)
    b = make_run(tmp_path / "seed1", "motif", 5)
    out = tmp_path / "r"
    assert main(["report", str(a), str(b), "--out", str(out), "--no-plots"]) == 0
    md = (out / "comparison.md").read_text()
    assert "motif (seed0)" in md and "motif (seed1)" in md
    assert not list(out.glob("*.png"))


def test_results_in_an_eval_subfolder_and_default_method(tmp_path):
    run = tmp_path / "my-run"
    make_run(run / "eval", "motif", 5, metadata=False)
    (run / "eval" / "manifest.json").unlink()
    loaded = load_run(run)
    assert (loaded.method, loaded.shots) == ("my-run", None)


def test_report_bad_input(tmp_path, capsys):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "results.json").write_text('{"global": ')
    assert main(["report", str(bad), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert str(bad / "results.json") in err and "not valid JSON" in err
    assert main(["report", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 1
    assert "no such run directory" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["report", str(empty), "--out", str(tmp_path / "o")]) == 1
    assert "no results.json" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("shots", ["five"])
def test_bad_shot_count_in_manifest(tmp_path, shots, capsys):
    run = make_run(tmp_path / "r", "motif", 5, metadata=False)
    (run / "manifest.json").write_text(json.dumps({"method": "motif", "shots": shots}))
    assert main(["report", str(run), "--out", str(tmp_path / "o")]) == 1
    assert "not an integer" in capsys.readouterr().err
