import math

import pytest
import torch

from motif_rl.config import TokenizerLossConfig
from motif_rl.tokenizer.discriminator import EmbodimentDiscriminator
from motif_rl.tokenizer.loss import (
    MotifTokenizerLoss,
    codebook_loss,
    commitment_loss,
    embodiment_adversarial_loss,
    masked_mse,
    progress_soft_infonce,
    segment_embeddings,
    total_loss,
    window_progress,
)
from motif_rl.tokenizer.model import MotifTokenizer


def test_masked_mse_by_hand():
    x = torch.tensor([[[1.0, 2.0], [3.0, 4.0]]])  # (1, 2, 2)
    x_hat = torch.tensor([[[0.0, 2.0], [0.0, 0.0]]])
    mask = torch.tensor([[True, False]])
    assert masked_mse(x, x_hat, mask).item() == pytest.approx(
        (1.0 + 0.0) / 2
    )  # second step ignored
    assert masked_mse(x, x_hat, torch.ones(1, 2, dtype=torch.bool)).item() == pytest.approx(
        (1 + 0 + 9 + 16) / 4
    )


def test_codebook_and_commitment_terms_by_hand():
    z_e = torch.tensor([[1.0, 2.0]], requires_grad=True)
    z_q = torch.tensor([[0.0, 4.0]], requires_grad=True)
    cb, cm = codebook_loss(z_e, z_q), commitment_loss(z_e, z_q)
    assert cb.item() == pytest.approx((1 + 4) / 2) and cm.item() == pytest.approx(2.5)
    cb.backward()
    assert z_e.grad is None and z_q.grad is not None  # sg(z_e): only the codebook moves
    z_q.grad = None
    commitment_loss(z_e, z_q).backward()
    assert z_q.grad is None and z_e.grad is not None  # sg(z_q): only the encoder moves


def _infonce_by_hand(e, labels, p, sigma, gamma):
    B = len(e)
    total, n = 0.0, 0
    for i in range(B):
        num = sum(
            math.exp(-((abs(p[i] - p[j]) / sigma) ** 2))
            * math.exp(sum(a * b for a, b in zip(e[i], e[j])) / gamma)
            for j in range(B)
            if j != i and labels[j] == labels[i]
        )
        den = sum(
            math.exp(sum(a * b for a, b in zip(e[i], e[k])) / gamma) for k in range(B) if k != i
        )
        if any(labels[j] == labels[i] for j in range(B) if j != i):
            total += -math.log(num / den)
            n += 1
    return total / n


def test_progress_soft_infonce_matches_the_paper_equation():
    e = [[1.0, 0.0], [0.6, 0.8], [0.0, 1.0], [-0.8, 0.6], [0.28, 0.96]]
    labels = [0, 0, 1, 1, 2]  # the last window has no partner: not an anchor
    p = [0.1, 0.15, 0.5, 0.9, 0.3]
    got = progress_soft_infonce(
        torch.tensor(e), torch.tensor(labels), torch.tensor(p), sigma=0.2, temperature=0.5
    )
    assert got.item() == pytest.approx(_infonce_by_hand(e, labels, p, 0.2, 0.5), rel=1e-5)


def test_infonce_prefers_aligned_same_phase_pairs():
    lab, p = torch.tensor([0, 0, 1, 1]), torch.tensor([0.1, 0.12, 0.5, 0.52])
    aligned = torch.tensor([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    shuffled = torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    assert progress_soft_infonce(aligned, lab, p, 0.1, 0.1) < progress_soft_infonce(
        shuffled, lab, p, 0.1, 0.1
    )


def test_infonce_without_any_pair_is_zero():
    out = progress_soft_infonce(torch.eye(3), torch.tensor([0, 1, 2]), torch.zeros(3), 0.1, 0.1)
    assert out.item() == 0.0


def test_adversarial_loss_by_hand():
    logits = torch.tensor([[[2.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])  # (B=1, M=2, R=3)
    ce, acc = embodiment_adversarial_loss(logits, torch.tensor([0]))
    by_hand = 0.5 * (-math.log(math.exp(2) / (math.exp(2) + 2)) + -math.log(1 / 3))
    assert ce.item() == pytest.approx(by_hand, rel=1e-6)
    assert acc.item() == pytest.approx(1.0)  # token 1 ties: argmax picks class 0


def test_helpers():
    z = torch.tensor([[[3.0, 0.0], [1.0, 0.0]]])
    assert torch.allclose(segment_embeddings(z), torch.tensor([[1.0, 0.0]]))
    prog = torch.tensor([[0.2, 0.4, 1.0]])
    assert window_progress(prog, torch.tensor([[True, True, False]])).item() == pytest.approx(0.3)


def _loss(tiny_cfg, **kw):
    torch.manual_seed(0)
    model = MotifTokenizer(tiny_cfg, 32)
    disc = EmbodimentDiscriminator.from_config(tiny_cfg)
    return MotifTokenizerLoss(model, disc, TokenizerLossConfig(**kw))


def test_loss_module_terms_and_switches(tiny_cfg, batch):
    out = _loss(tiny_cfg)(batch)
    assert {"loss_recon", "loss_codebook", "loss_commitment", "loss_nce", "loss_adv"} <= set(
        out.keys()
    )
    assert out["loss_nce"].item() == pytest.approx(0.1 * out["nce"].item(), rel=1e-6)
    assert out["loss_adv"].item() == pytest.approx(0.1 * out["adv_ce"].item(), rel=1e-6)
    assert torch.isclose(total_loss(out), sum(out[k] for k in out.keys() if k.startswith("loss_")))
    off = _loss(tiny_cfg, use_nce=False, use_adv=False)(batch)
    assert (
        "loss_nce" not in off.keys()
        and "loss_adv" not in off.keys()
        and "disc_accuracy" not in off.keys()
    )
    with pytest.raises(ValueError, match="EmbodimentDiscriminator"):
        MotifTokenizerLoss(MotifTokenizer(tiny_cfg, 32), None, TokenizerLossConfig())


def test_vq_part_of_the_module_by_hand(tiny_cfg, batch):
    loss = _loss(tiny_cfg, beta=0.25).eval()
    out = loss(batch)
    model = loss.tokenizer
    z_e, z_q, _, recon = model(batch["pose_window"], batch["window_progress"], batch["window_mask"])
    mask = batch["window_mask"]
    assert out["loss_recon"].item() == pytest.approx(
        masked_mse(model.normalize(batch["pose_window"]), model.normalize(recon), mask).item(),
        rel=1e-5,
    )
    assert out["loss_codebook"].item() == pytest.approx((z_q - z_e).pow(2).mean().item(), rel=1e-5)
    assert out["loss_commitment"].item() == pytest.approx(
        0.25 * (z_q - z_e).pow(2).mean().item(), rel=1e-5
    )


def test_grl_makes_the_encoder_maximise_the_discriminator_loss(tiny_cfg, batch):
    """d loss_adv / d z_e through the GRL is minus the plain gradient; the discriminator's is not
    flipped."""
    loss = _loss(tiny_cfg, use_nce=False).eval()
    model, disc = loss.tokenizer, loss.discriminator
    z_e = (
        model.encode(batch["pose_window"], batch["window_progress"], batch["window_mask"])
        .detach()
        .requires_grad_(True)
    )
    ce, _ = embodiment_adversarial_loss(disc(z_e), batch["robot_id"])
    (g_rev,) = torch.autograd.grad(ce, z_e)
    z2 = z_e.detach().clone().requires_grad_(True)
    ce2, _ = embodiment_adversarial_loss(disc.classifier(z2), batch["robot_id"])  # no GRL
    (g_plain,) = torch.autograd.grad(ce2, z2)
    assert torch.allclose(g_rev, -g_plain)
    # the discriminator's own parameters get the ordinary (descent) gradient
    w = next(disc.classifier.parameters())
    (gw_rev,) = torch.autograd.grad(embodiment_adversarial_loss(disc(z_e), batch["robot_id"])[0], w)
    (gw_plain,) = torch.autograd.grad(
        embodiment_adversarial_loss(disc.classifier(z_e), batch["robot_id"])[0], w
    )
    assert torch.allclose(gw_rev, gw_plain)
