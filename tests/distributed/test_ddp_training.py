"""DDP training with torchrun: 2 gloo ranks on CPU run every stage (one job, ``ddp_job.py``), then
the ranks' parameters, the run dirs, the DDP resume and the 2 x B/2 gradient are checked here."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from motif_rl.checkpoint import load_checkpoint

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import ddp_job  # noqa: E402

STAGES = ("tokenizer", "predictor", "policy", "baseline_dp")


def torchrun(
    nproc: int, *args: str, env: dict | None = None, timeout: float = 240
) -> subprocess.CompletedProcess:
    """``torchrun --standalone --nproc-per-node nproc ARGS``; on a timeout the whole process
    group is stopped."""
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        f"--nproc-per-node={nproc}",
        *args,
    ]
    proc = subprocess.Popen(
        cmd,
        env={**os.environ, "OMP_NUM_THREADS": "1", **(env or {})},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # torchrun and its ranks (their own session)
        out, err = proc.communicate()
        pytest.fail(f"torchrun did not finish in {timeout} s:\n{out[-3000:]}\n{err[-5000:]}")
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    root = tmp_path_factory.mktemp("ddp")
    (root / "tiny.yaml").write_text(ddp_job.RECIPE)
    run = torchrun(
        2,
        str(HERE / "ddp_job.py"),
        str(root),
        env={"MOTIF_HOME": str(root / "home"), "MOTIF_DATA_CACHE": str(root / "cache")},
    )
    assert run.returncode == 0, f"torchrun job failed:\n{run.stdout[-4000:]}\n{run.stderr[-6000:]}"
    reports = [json.loads((root / f"report_rank{r}.json").read_text()) for r in range(2)]
    return root, reports, run.stdout


@pytest.mark.parametrize("stage", STAGES)
def test_ranks_see_different_windows_and_end_with_identical_parameters(job, stage):
    _, (r0, r1), _ = job
    assert r0["world_size"] == r1["world_size"] == 2
    a, b = r0[stage], r1[stage]
    assert a["first_batch"] != b["first_batch"]  # each rank drew its own windows (seed + rank)
    assert a["start_sha"] == b["start_sha"]  # the same initial weights ...
    assert a["end_sha"] != a["start_sha"]  # ... trained ...
    assert a["end_sha"] == b["end_sha"]  # ... into the same weights on both ranks
    assert a["final"] == b["final"]  # every rank is handed rank 0's checkpoint


@pytest.mark.parametrize("stage", STAGES)
def test_rank_0_alone_writes_checkpoints_and_metrics(job, stage):
    root, (r0, _), _ = job
    assert not (root / stage / "rank1").exists()  # rank 1's run dir was never created
    run = root / stage / "rank0"
    assert (run / "metrics.csv").is_file() and (run / "tb").is_dir()
    ck = load_checkpoint(run, with_train_state=True)
    assert Path(r0[stage]["final"]) == ck.path
    assert (
        ck.manifest["distributed"]["world_size"] == 2
        and ck.manifest["distributed"]["backend"] == "gloo"
    )
    assert (
        ck.manifest["distributed"]["effective_batch_size"]
        == 2 * ck.manifest["distributed"]["batch_size_per_rank"]
    )
    assert len(ck.train_state["rank_rng"]) == 2
    assert not any(
        k.startswith(("module.", "ddp.")) or ".module." in k for k in ck.model_state
    )  # no DDP prefixes
    rows = [line.split(",") for line in (run / "metrics.csv").read_text().splitlines()[1:]]
    steps = [int(s) for s, name, _ in rows if name == "train/lr"]
    assert steps == sorted(set(steps)) and steps  # one row per logged step: rank 0 alone logged
    if stage == "predictor":
        assert (run / "eval.json").is_file()


def test_checkpoints_load_like_single_process_ones(job):
    """A DDP-trained tokenizer loads with the ordinary loader (plain state-dict keys)."""
    from motif_rl.tokenizer.pretrained import load_tokenizer

    root, (r0, _), _ = job
    tokenizer, _, ckpt = load_tokenizer(r0["tokenizer"]["final"])
    assert (
        ckpt.manifest["stage"] == "tokenizer" and sum(p.numel() for p in tokenizer.parameters()) > 0
    )


def test_resume_under_ddp_is_bit_exact(job):
    root, (r0, r1), _ = job
    assert r0["resume_straight"].endswith("step_00000004") and r0["resume_resumed"].endswith(
        "step_00000004"
    )
    a, b = Path(r0["resume_straight"]), Path(r0["resume_resumed"])
    wa, wb = load_file(str(a / "model.safetensors")), load_file(str(b / "model.safetensors"))
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
    sa, sb = (
        load_file(str(a / "train_state.safetensors")),
        load_file(str(b / "train_state.safetensors")),
    )
    assert all(torch.equal(sa[k], sb[k]) for k in sa)  # every rank's RNG streams continued exactly


def test_two_ranks_with_half_batches_give_the_one_rank_full_batch_gradient(job):
    from motif_rl.tokenizer.loss import total_loss

    root, (r0, r1), _ = job
    loss_module, batch = ddp_job.equivalence_setup()
    loss = total_loss(loss_module(batch))
    loss.backward()
    assert (r0["equivalence_loss"] + r1["equivalence_loss"]) / 2 == pytest.approx(
        float(loss.detach()), rel=1e-5
    )
    ddp_grads = load_file(str(root / "ddp_grads.safetensors"))
    full = {n: p.grad for n, p in loss_module.named_parameters() if p.grad is not None}
    assert ddp_grads.keys() == full.keys() and len(full) > 10
    for name, grad in full.items():
        torch.testing.assert_close(ddp_grads[name], grad, rtol=1e-4, atol=1e-6, msg=name)


def test_the_start_reports_effective_batch_and_lr(job):
    _, _, stdout = job
    assert (
        "[train tokenizer] 2 ranks (gloo, cpu): batch 8 per rank x 2 = effective batch 16; "
        "peak lr 0.001" in stdout
    )
    assert stdout.count("[train tokenizer] 2 ranks") == 4  # rank 0 only (4 tokenizer runs)


def test_cli_nproc_relaunches_itself_under_torchrun(tmp_path, monkeypatch, capsys):
    from motif_rl.cli import main

    monkeypatch.delenv("WORLD_SIZE", raising=False)
    monkeypatch.setenv("MOTIF_HOME", str(tmp_path / "home"))
    (tmp_path / "tiny.yaml").write_text(ddp_job.RECIPE)
    out = tmp_path / "run"
    rc = main(
        [
            "train",
            "tokenizer",
            "--recipe",
            str(tmp_path / "tiny.yaml"),
            "--out",
            str(out),
            "--no-progress",
            "--nproc",
            "2",
            *ddp_job.TINY_TOKENIZER,
            "tokenizer.train.max_steps=2",
        ]
    )
    assert rc == 0
    assert (
        "torch.distributed.run --standalone --nproc-per-node=2 -m motif_rl.cli train tokenizer"
        in capsys.readouterr().out
    )
    assert load_checkpoint(out).manifest["distributed"]["world_size"] == 2
