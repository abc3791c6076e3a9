"""The block `motif-rl run` ends with, from a fake run folder and a real results.json."""

import json
import shutil
from pathlib import Path

from motif_rl.recipes.summary import print_run_summary, run_summary

RESULTS = Path(__file__).parents[2] / "docs" / "results" / "quickstart-d40.json"


def _fake_run(root: Path, eval_step: bool = True) -> Path:
    run = root / "runs" / "quickstart" / "2891541263"
    stages = root / "runs" / "_stages"
    steps = {
        "demos": {"output": str(root / "demos"), "seconds": 725.0},
        "tokenizer": {
            "output": str(stages / "tokenizer/f89b/checkpoints/step_00000800"),
            "stage_dir": str(stages / "tokenizer/f89b"),
            "hash": "f89b",
            "reused": True,
            "seconds": 0.1,
        },
        "predictor": {
            "output": str(stages / "predictor/6288/checkpoints/step_00001000"),
            "hash": "6288",
            "reused": False,
            "seconds": 312.4,
        },
        "policy": {
            "output": str(stages / "policy/14b1/checkpoints/step_00001404"),
            "hash": "14b1",
            "reused": False,
            "seconds": 4000.0,
        },
    }
    if eval_step:
        steps["eval"] = {"output": str(run / "eval"), "seconds": 600.0}
        (run / "eval" / "videos").mkdir(parents=True)
        shutil.copy(RESULTS, run / "eval" / "results.json")
        for name in ("results.md", "pairs.png", "videos/panda_PushCube_1000000_ok.mp4"):
            (run / "eval" / name).write_bytes(b"")
    run.mkdir(parents=True, exist_ok=True)
    (run / "run.json").write_text(json.dumps({"recipe": "quickstart", "steps": steps}))
    return run


def test_the_summary_names_stages_results_and_files(tmp_path, capsys):
    run = _fake_run(tmp_path)
    print_run_summary(run)
    text = capsys.readouterr().out
    lines = text.splitlines()
    assert lines[0].startswith("== motif-rl run: quickstart ==")
    assert f"run dir   {run}" in text and f"demos     {tmp_path / 'demos'}  12 min 05 s" in text
    tok = next(line for line in lines if "tokenizer" in line)
    assert tok.startswith("trained   tokenizer  ") and tok.endswith("step_00000800  reused")
    assert any(line.endswith("step_00001000  5 min 12 s") for line in lines)
    assert any(line.endswith("step_00001404  1 h 06 min") for line in lines)
    # the table: per robot Global / Transfer, then all robots (docs/results/quickstart-d40.json)
    table = {line.split()[-3]: line.split()[-2:] for line in lines if line.count(".") == 2}
    assert table["panda"] == ["85.0", "100.0"] and table["widowxai"] == ["20.0", "0.0"]
    assert any(line.split()[-2:] == ["61.7", "56.7"] and "all robots" in line for line in lines)
    assert "(10 episodes per pair)" in text
    assert f"report    {run / 'eval' / 'results.md'}" in text
    assert f"plots     {run / 'eval' / 'pairs.png'}" in text
    assert f"videos    {run / 'eval' / 'videos'} (1 mp4)" in text
    assert "FAILED" not in text and lines[-1] == "=" * 88


def test_failed_pairs_incomplete_results_and_runs_without_evaluation(tmp_path):
    run = _fake_run(tmp_path)
    res = json.loads(RESULTS.read_text())
    res.update(
        complete=False,
        missing_pairs=["xarm6/PullCube"],
        errors=[{"pair": "xarm6/PullCube", "message": "worker died (exit code -9)\ntrace"}],
    )
    text = run_summary(run, results=res)
    assert "INCOMPLETE: not evaluated yet: xarm6/PullCube" in text
    assert "FAILED    xarm6/PullCube: worker died (exit code -9)" in text and "trace" not in text

    no_eval = _fake_run(tmp_path / "b", eval_step=False)
    text = run_summary(no_eval)
    assert "results   no evaluation in this run (run.eval=false)" in text
    assert "plots" not in text and "videos" not in text

    (run / "eval" / "results.json").write_text("{not json")
    assert f"no readable results.json in {run / 'eval'}" in run_summary(run)
    assert "trained   nothing yet" in run_summary(tmp_path / "empty")
