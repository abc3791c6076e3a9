import json
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from motif_rl.checkpoint import load_checkpoint
from motif_rl.config import load_recipe
from motif_rl.train.loop import NonFiniteLossError
from motif_rl.train.tokenizer import train_tokenizer

sys.path.insert(0, str(Path(__file__).parent))
from toy_windows import ToyWindowSource  # noqa: E402

TINY = [
    "tokenizer.model.d_model=16",
    "tokenizer.model.latent_dim=8",
    "tokenizer.model.encoder_layers=1",
    "tokenizer.model.decoder_layers=1",
    "tokenizer.model.num_heads=2",
    "tokenizer.model.codebook_size=16",
    "tokenizer.model.discriminator_hidden=16",
    "tokenizer.model.reinit_every=1",
    "tokenizer.train.batch_size=8",
    "tokenizer.train.log_every=1",
    "tokenizer.train.num_threads=1",
]


def _sources(**kw):
    return ToyWindowSource(**kw), ToyWindowSource(seed=1)


def test_two_step_smoke_from_the_cpu_recipe(tmp_path):
    cfg = load_recipe("cpu", TINY + ["tokenizer.train.max_steps=2"])
    final = train_tokenizer(cfg, tmp_path, sources=_sources(), progress=False)
    ck = load_checkpoint(final, with_train_state=True)
    assert (
        ck.train_state["step"] == 2
        and ck.manifest["stage"] == "tokenizer"
        and ck.manifest["seed"] == 0
    )
    assert "commit" in ck.manifest["git"] and ck.manifest["split"]["subset"] == "train"
    assert ck.config["tokenizer"]["model"]["d_model"] == 16
    assert set(ck.normalization) == {"pose_mean", "pose_std"}
    names = {line.split(",")[1] for line in (tmp_path / "metrics.csv").read_text().splitlines()[1:]}
    for name in (
        "train/loss_recon",
        "train/loss_codebook",
        "train/loss_commitment",
        "train/loss_nce",
        "train/loss_adv",
        "train/perplexity",
        "train/dead_codes",
        "train/disc_accuracy",
        "val/loss_recon",
    ):
        assert name in names, name
    assert any((tmp_path / "tb").iterdir())
    with pytest.raises(FileExistsError, match="--resume"):
        train_tokenizer(cfg, tmp_path, sources=_sources(), progress=False)


def test_resume_is_bit_exact(tmp_path):
    straight = load_recipe(
        "cpu",
        TINY
        + [
            "tokenizer.train.max_steps=4",
            "tokenizer.train.checkpoint_every=2",
            "tokenizer.model.dropout=0.1",
        ],
    )
    a = train_tokenizer(straight, tmp_path / "a", sources=_sources(), progress=False)
    first = load_recipe(
        "cpu",
        TINY
        + [
            "tokenizer.train.max_steps=2",
            "tokenizer.train.checkpoint_every=2",
            "tokenizer.model.dropout=0.1",
        ],
    )
    train_tokenizer(first, tmp_path / "b", sources=_sources(), progress=False)
    b = train_tokenizer(
        straight, tmp_path / "b", resume=True, sources=_sources(), progress=False
    )  # a fresh process would rebuild the same way
    assert a.name == b.name == "step_00000004"
    wa, wb = load_file(str(a / "model.safetensors")), load_file(str(b / "model.safetensors"))
    assert wa.keys() == wb.keys()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    sa, sb = (
        load_file(str(a / "train_state.safetensors")),
        load_file(str(b / "train_state.safetensors")),
    )
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert (tmp_path / "b" / "metrics.csv").read_text().count("\n4,train/loss_recon") == 1


def test_resume_rejects_another_config(tmp_path):
    cfg = load_recipe("cpu", TINY + ["tokenizer.train.max_steps=1"])
    train_tokenizer(cfg, tmp_path, sources=_sources(), progress=False)
    other = load_recipe("cpu", TINY + ["tokenizer.train.max_steps=2", "tokenizer.loss.beta=0.5"])
    with pytest.raises(Exception, match="tokenizer.loss.beta"):
        train_tokenizer(other, tmp_path, resume=True, sources=_sources(), progress=False)


def test_nan_loss_stops_and_keeps_the_last_good_checkpoint(tmp_path):
    cfg = load_recipe(
        "cpu", TINY + ["tokenizer.train.max_steps=6", "tokenizer.train.checkpoint_every=2"]
    )
    # sample calls: 16 for pose statistics, then one per step; call 16 + 4 = step index 3
    train, val = ToyWindowSource(nan_at_call=16 + 4), ToyWindowSource(seed=1)
    with pytest.raises(
        NonFiniteLossError,
        match=r"non-finite at step 3.*Last finite values \(step 2\): loss_recon=.*step_00000002",
    ):
        train_tokenizer(cfg, tmp_path, sources=(train, val), progress=False)
    assert load_checkpoint(tmp_path).train_state is None  # loads fine
    assert load_checkpoint(tmp_path, with_train_state=True).train_state["step"] == 2


def test_cli_trains_on_generated_demos_and_analyzes(tmp_path, monkeypatch):
    from motif_rl.cli import main

    monkeypatch.setenv("MOTIF_HOME", str(tmp_path / "home"))
    recipe = tmp_path / "tiny.yaml"
    recipe.write_text(
        "base: cpu\nname: tiny\ndata:\n  source: synthetic\n  allocation:\n"
        "    panda: {PushCube: full, PickCube: full}\n    xarm6: {PushCube: full, PickCube: full}\n"
        "  shots: 1\n  full_demos: 3\n  val_fraction: 0.34\n"
        "  synthetic_min_steps: 20\n  synthetic_max_steps: 30\n"
    )
    out = tmp_path / "run"
    rc = main(
        [
            "train",
            "tokenizer",
            "--recipe",
            str(recipe),
            "--out",
            str(out),
            "--no-progress",
            *TINY,
            "tokenizer.train.max_steps=2",
        ]
    )
    assert rc == 0
    ck = load_checkpoint(out)
    assert (
        ck.manifest["dataset"]["source"] == "synthetic"
        and ck.manifest["dataset"]["num_train_windows"] > 0
    )
    assert (
        main(
            [
                "train",
                "tokenizer",
                "--recipe",
                str(recipe),
                "--out",
                str(out),
                "--no-progress",
                "tokenizer.train.epoch=1",
            ]
        )
        == 2
    )  # typo'd key
    assert (
        main(["analyze", "tokenizer", str(out), "--windows", "64", "--out", str(tmp_path / "ana")])
        == 0
    )
    report = json.loads((tmp_path / "ana" / "report.json").read_text())
    assert report["windows"] == 64 and len(report["codebook"]["counts"]) == 16
    assert (tmp_path / "ana" / "codebook_usage.png").stat().st_size > 0 and (
        tmp_path / "ana" / "embeddings_pca.png"
    ).stat().st_size > 0
    assert main(["analyze", "tokenizer", str(tmp_path / "nothing")]) == 1
