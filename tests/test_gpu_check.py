"""scripts/gpu_check.sh: skips cleanly without CUDA, stays within its time budget."""

import argparse
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).parents[1]
SCRIPT = ROOT / "scripts" / "gpu_check.sh"


def _helper():
    spec = importlib.util.spec_from_file_location("gpu_check", ROOT / "bench" / "gpu_check.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.skipif(torch.cuda.is_available(), reason="with CUDA the script runs for minutes")
def test_script_skips_without_cuda_and_exits_0(tmp_path):
    out = subprocess.run(
        [str(SCRIPT), str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=60,
        env={"PATH": "/usr/bin:/bin", "PYTHON": sys.executable, "HOME": str(tmp_path)},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("skipped: no CUDA device (")
    assert "RESULT" not in out.stdout and not (tmp_path / "out").exists()  # no part ran


def test_script_fails_when_torch_cannot_be_asked(tmp_path):
    fake = tmp_path / "python"
    fake.write_text("#!/bin/sh\necho 'ModuleNotFoundError: torch' >&2\nexit 1\n")
    fake.chmod(0o755)
    out = subprocess.run(
        [str(SCRIPT)],
        capture_output=True,
        text=True,
        timeout=30,
        env={"PATH": "/usr/bin:/bin", "PYTHON": str(fake)},
    )
    assert out.returncode == 1 and "ModuleNotFoundError: torch" in out.stderr
    assert "skipped" not in out.stdout


def test_part_time_limits_fit_the_8_minute_budget():
    text = SCRIPT.read_text()
    limits = [int(s) for s in re.findall(r"^part \S+ (\d+) ", text, flags=re.M)]
    probe = int(
        re.search(r"timeout --kill-after=2 (\d+) \"\$PY\" bench/gpu_check.py cuda", text)[1]
    )
    assert len(limits) == 5 and probe + sum(limits) + 2 * (len(limits) + 1) <= 8 * 60


def test_cuda_probe_exit_code_matches_torch():
    code = _helper().main(["cuda"])
    assert code == (0 if torch.cuda.is_available() else 3)


def test_steady_rate_excludes_the_first_logged_steps(tmp_path):
    # batch 8: 10 steps in 4 s (warm-up), then 2 s per 10 steps -> 40 windows/s steady
    csv = tmp_path / "metrics.csv"
    rows = [(10, 80 / 4), (20, 160 / 6), (30, 240 / 8)]
    csv.write_text(
        "step,name,value\n"
        + "".join(f"{k},train/loss,0.1\n{k},train/windows_per_s,{r}\n" for k, r in rows)
    )
    assert _helper().steady_windows_per_s(csv, 8) == pytest.approx(40.0)
    csv.write_text("step,name,value\n10,train/windows_per_s,20\n")
    with pytest.raises(RuntimeError, match="raise --steps"):
        _helper().steady_windows_per_s(csv, 8)


def test_stage3_overrides_load_as_the_paper_preset():
    from motif_rl.config import load_recipe

    helper = _helper()
    args = argparse.Namespace(device="cuda", amp="on", steps=60, log_every=10, batch=0)
    cfg = load_recipe("paper", helper.stage3_overrides(args))
    assert cfg.policy.train.amp and cfg.device == "cuda" and cfg.data.source == "synthetic"
    assert (cfg.policy.model.num_layers, cfg.policy.model.hidden_size) == (16, 512)
    assert cfg.predictor.encoders.vision == "none" and cfg.predictor.model.depth == 6
