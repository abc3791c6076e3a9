"""The Stage III loop: 2-step smoke test from the cpu recipe, checkpoint round trip, resume, NaN
guard."""

import pytest
import torch
from safetensors.torch import load_file

from motif_rl.checkpoint import CheckpointError, load_checkpoint
from motif_rl.config import load_recipe
from motif_rl.policy.conditioning import Conditioning
from motif_rl.train.policy import train_policy

from .conftest import tiny_conditioning

TINY = [
    "policy.model.hidden_size=16",
    "policy.model.num_layers=1",
    "policy.model.num_heads=2",
    "policy.model.projector_hidden=16",
    "policy.model.time_frequency_dim=16",
    "policy.train.batch_size=8",
    "policy.train.log_every=1",
    "policy.train.val_batches=1",
    "policy.train.num_threads=1",
    # the loop and actor tests keep the frozen Stage II context (test_observation.py covers the
    # policy's own task-state encoder, the cpu preset's value)
    "policy.model.context=stage2",
]


def _recipe(*extra):
    cfg = load_recipe("cpu", TINY + list(extra))
    return cfg, cfg.policy


def test_cpu_recipe_has_the_policy_section():
    cfg = load_recipe("cpu")
    pcfg = cfg.policy
    assert cfg.name == "cpu" and pcfg.motif == "predicted" and pcfg.train.batch_size == 64
    assert (
        pcfg.model.hidden_size == 128
        and pcfg.flow.inference_steps == 4
        and pcfg.model.dropout == 0.0
    )
    paper = load_recipe("paper").policy
    assert (
        paper.model.num_layers,
        paper.model.hidden_size,
        paper.model.num_heads,
        paper.model.dropout,
    ) == (16, 512, 8, 0.2)
    assert (
        paper.flow.beta_alpha,
        paper.flow.beta_beta,
        paper.flow.noise_scale,
        paper.flow.num_buckets,
    ) == (1.5, 1.0, 0.999, 1000)
    none = load_recipe("cpu", ["policy.motif=none"]).policy
    assert none.motif == "none"
    with pytest.raises(Exception, match="policy.motif"):
        load_recipe("cpu", ["policy.motif=maybe"])


@pytest.mark.parametrize("motif", ["predicted", "none", "ground_truth"])
def test_two_step_smoke(tmp_path, synthetic_sources, motif):
    cfg, pcfg = _recipe("policy.train.max_steps=2", f"policy.motif={motif}")
    final = train_policy(
        cfg, pcfg, tiny_conditioning(), tmp_path, sources=synthetic_sources, progress=False
    )
    ck = load_checkpoint(final, with_train_state=True)
    assert (
        ck.train_state["step"] == 2
        and ck.manifest["stage"] == "policy"
        and ck.manifest["motif"] == motif
    )
    assert ck.manifest["shapes"]["robots"] == ["panda", "xarm6", "widowxai"]
    assert ck.manifest["shapes"]["num_motifs"] == (0 if motif == "none" else 16)
    assert "codebook_sha256" in ck.manifest["conditioning"]
    assert any(k.startswith("normalization.action_low") for k in ck.normalization)
    assert (any(k.startswith("policy.motif_encoder") for k in ck.model_state)) == (motif != "none")
    names = {line.split(",")[1] for line in (tmp_path / "metrics.csv").read_text().splitlines()[1:]}
    assert {"train/loss_flow", "val/loss_flow", "train/grad_norm"} <= names
    with pytest.raises(FileExistsError, match="--resume"):
        train_policy(
            cfg, pcfg, tiny_conditioning(), tmp_path, sources=synthetic_sources, progress=False
        )


def test_resume_is_bit_exact_and_checks_the_tokenizer(tmp_path, synthetic_sources):
    straight = _recipe(
        "policy.train.max_steps=4", "policy.train.checkpoint_every=2", "policy.model.dropout=0.1"
    )
    first = _recipe(
        "policy.train.max_steps=2", "policy.train.checkpoint_every=2", "policy.model.dropout=0.1"
    )
    a = train_policy(
        *straight, tiny_conditioning(), tmp_path / "a", sources=synthetic_sources, progress=False
    )
    train_policy(
        *first, tiny_conditioning(), tmp_path / "b", sources=synthetic_sources, progress=False
    )
    b = train_policy(
        *straight,
        tiny_conditioning(),
        tmp_path / "b",
        resume=True,
        sources=synthetic_sources,
        progress=False,
    )
    wa, wb = load_file(str(a / "model.safetensors")), load_file(str(b / "model.safetensors"))
    assert a.name == b.name == "step_00000004" and wa.keys() == wb.keys()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    with pytest.raises(CheckpointError, match="another Stage I tokenizer"):
        train_policy(
            *straight,
            tiny_conditioning(seed=5),
            tmp_path / "b",
            resume=True,
            sources=synthetic_sources,
            progress=False,
        )


def test_nan_loss_stops_with_a_clear_error(tmp_path, synthetic_sources):
    from motif_rl.train.loop import NonFiniteLossError

    cond = tiny_conditioning()
    with torch.no_grad():
        next(cond.context.parameters()).fill_(float("nan"))
    cfg, pcfg = _recipe("policy.train.max_steps=2")
    with pytest.raises(NonFiniteLossError, match=r"non-finite at step 0 \(non-finite: loss_flow"):
        train_policy(
            cfg,
            pcfg,
            Conditioning(cond.context, cond.predictor, cond.tokenizer),
            tmp_path,
            sources=synthetic_sources,
            progress=False,
        )
