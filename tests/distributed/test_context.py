"""DistContext without a process group: one-rank no-ops, per-rank seeds, --nproc, the amp field,
checkpoints of earlier versions resuming; the CUDA path (bf16 autocast, NCCL) where a GPU exists."""

import argparse
import json
import sys
from pathlib import Path

import pytest
import torch

from motif_rl.config import TrainConfig, load_recipe
from motif_rl.distributed import DistContext
from motif_rl.distributed.launch import command_words, should_relaunch
from motif_rl.rng import seed_everything
from motif_rl.train.metrics import MetricsLogger, rank_logger

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "train"))
from toy_windows import ToyWindowSource  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ddp_job import TINY_TOKENIZER  # noqa: E402


def test_one_process_context_is_a_no_op(tmp_path, monkeypatch):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    ctx = DistContext.from_env("cpu", amp=True)
    assert (ctx.rank, ctx.world_size, ctx.is_main, ctx.distributed, ctx.backend) == (
        0,
        1,
        True,
        False,
        None,
    )
    assert not ctx.amp  # bf16 autocast is CUDA-only
    assert ctx.mean({"a": 1.5}) == {"a": 1.5} and ctx.effective_batch_size(8) == 8
    gen = torch.Generator().manual_seed(3)
    assert ctx.seed_rank(0, gen) is gen
    calls = []
    path = ctx.save_on_main(
        lambda step, rank_rng: calls.append((step, rank_rng)) or tmp_path / "ck", 5, gen
    )
    assert calls == [(5, None)] and path == tmp_path / "ck"
    logger = rank_logger(ctx.is_main, tmp_path)
    assert isinstance(logger, MetricsLogger)
    logger.close()
    assert ctx.main_first(lambda: 7) == 7


def test_rank_1_draws_other_windows_than_rank_0_and_writes_nothing(tmp_path):
    source = ToyWindowSource()
    rank0 = DistContext(rank=0, world_size=2).seed_rank(0, seed_everything(0))
    rank1 = DistContext(rank=1, world_size=2).seed_rank(0, seed_everything(0))
    a, b = source.sample(16, rank0), source.sample(16, rank1)
    assert not torch.equal(a["pose_window"], b["pose_window"])
    again = DistContext(rank=1, world_size=2).seed_rank(0, seed_everything(0))
    assert torch.equal(
        source.sample(16, again)["pose_window"], b["pose_window"]
    )  # seed + rank: repeatable
    logger = rank_logger(DistContext(rank=1, world_size=2).is_main, tmp_path / "run")
    logger.log(1, {"x": 1.0})
    logger.close()
    assert not (tmp_path / "run").exists()


def test_restore_rank_rng_takes_this_ranks_state_or_reseeds():
    from motif_rl.rng import capture_rng

    ctx = DistContext(rank=1, world_size=2)
    gen = torch.Generator().manual_seed(11)
    saved = [capture_rng(torch.Generator().manual_seed(1)), capture_rng(gen)]
    want = torch.rand(3, generator=gen)
    other = torch.Generator().manual_seed(99)
    ctx.restore_rank_rng({"rank_rng": saved}, other, seed=0, step=4)
    assert torch.equal(torch.rand(3, generator=other), want)
    ctx.restore_rank_rng(
        {}, other, seed=0, step=4
    )  # a checkpoint of another world size: fresh stream seed + rank + step
    assert torch.equal(
        torch.rand(3, generator=other), torch.rand(3, generator=seed_everything(0 + 1 + 4))
    )


def test_nproc_rebuilds_the_command_without_itself(monkeypatch):
    args = argparse.Namespace(
        recipe="cpu",
        out=None,
        tokenizer="runs/t",
        resume=True,
        no_progress=False,
        nproc=2,
        overrides=["a.b=1"],
    )
    assert command_words(
        args, ["train", "predictor"], ("recipe", "tokenizer", "out"), ("resume", "no_progress")
    ) == ["train", "predictor", "--recipe", "cpu", "--tokenizer", "runs/t", "--resume", "a.b=1"]
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    assert should_relaunch(2) and not should_relaunch(1)
    monkeypatch.setenv("WORLD_SIZE", "2")
    assert not should_relaunch(2)  # already under torchrun


def test_amp_is_a_checked_train_field():
    assert TrainConfig().amp is False and TrainConfig(amp=True).amp
    with pytest.raises(ValueError, match="train.amp"):
        TrainConfig(amp="yes")
    cfg = load_recipe("cpu", ["tokenizer.train.amp=true"])
    assert cfg.tokenizer.train.amp is True


def test_a_checkpoint_written_before_the_amp_field_still_resumes(tmp_path):
    from motif_rl.checkpoint import load_checkpoint
    from motif_rl.train.tokenizer import train_tokenizer

    sources = (ToyWindowSource(), ToyWindowSource(seed=1))
    train_tokenizer(
        load_recipe("cpu", TINY_TOKENIZER + ["tokenizer.train.max_steps=1"]),
        tmp_path,
        sources=sources,
        progress=False,
    )
    config = tmp_path / "checkpoints" / "step_00000001" / "config.json"
    old = json.loads(config.read_text())
    del old["tokenizer"]["train"]["amp"]  # as written by the version before this field
    config.write_text(json.dumps(old))
    final = train_tokenizer(
        load_recipe("cpu", TINY_TOKENIZER + ["tokenizer.train.max_steps=2"]),
        tmp_path,
        resume=True,
        sources=sources,
        progress=False,
    )
    assert load_checkpoint(final).manifest["step"] == 2


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_bf16_autocast_on_cuda_trains_the_tokenizer(tmp_path):
    from motif_rl.checkpoint import load_checkpoint
    from motif_rl.train.tokenizer import train_tokenizer

    ctx = DistContext.from_env("cuda", amp=True)
    assert ctx.amp and ctx.device.type == "cuda"
    with ctx.autocast():
        assert (
            torch.ones(2, 2, device="cuda") @ torch.ones(2, 2, device="cuda")
        ).dtype == torch.bfloat16
    cfg = load_recipe(
        "cpu",
        TINY_TOKENIZER + ["device=cuda", "tokenizer.train.amp=true", "tokenizer.train.max_steps=2"],
    )
    final = train_tokenizer(
        cfg, tmp_path, sources=(ToyWindowSource(), ToyWindowSource(seed=1)), progress=False
    )
    ck = load_checkpoint(final)
    assert ck.config["tokenizer"]["train"]["amp"] is True and all(
        v.dtype == torch.float32 for k, v in ck.model_state.items() if v.is_floating_point()
    )


@pytest.mark.cuda
@pytest.mark.skipif(
    torch.cuda.device_count() < 2, reason="needs 2 CUDA devices (one per NCCL rank)"
)
def test_two_nccl_ranks_train_the_tokenizer(tmp_path):
    import ddp_job
    from test_ddp_training import torchrun

    (tmp_path / "tiny.yaml").write_text(ddp_job.RECIPE)
    script = tmp_path / "nccl_job.py"
    script.write_text(
        "import sys\nfrom pathlib import Path\nfrom motif_rl.config import load_recipe\n"
        "from motif_rl.distributed import DistContext, shutdown\n"
        "from motif_rl.train.tokenizer import train_tokenizer\n"
        f"sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})\n"
        "from ddp_job import TINY_TOKENIZER\n"
        "root = Path(sys.argv[1])\n"
        "train_tokenizer(load_recipe(str(root / 'tiny.yaml'), TINY_TOKENIZER + ['device=cuda', "
        "'tokenizer.train.amp=true', 'tokenizer.train.max_steps=2']), root / 'run', "
        "progress=False)\n"
        "assert DistContext.from_env('cuda').backend == 'nccl'\nshutdown()\n"
    )
    run = torchrun(2, str(script), str(tmp_path), env={"MOTIF_HOME": str(tmp_path / "home")})
    assert run.returncode == 0, run.stderr[-4000:]
    assert (
        json.loads(
            (tmp_path / "run" / "checkpoints" / "step_00000002" / "manifest.json").read_text()
        )["distributed"]["backend"]
        == "nccl"
    )
