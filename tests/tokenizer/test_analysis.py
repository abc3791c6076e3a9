import json

import pytest
import torch

from motif_rl.tokenizer.analysis import (
    analyze_windows,
    cross_embodiment_retrieval,
    linear_probe,
    reconstruction_metrics,
)
from motif_rl.tokenizer.model import MotifTokenizer

from .conftest import window_batch


def test_reconstruction_metrics():
    x = torch.randn(4, 8, 3)
    mask = torch.ones(4, 8, dtype=torch.bool)
    perfect = reconstruction_metrics(x, x.clone(), mask)
    assert perfect["mse"] == 0.0 and perfect["r2"] == pytest.approx(1.0)
    real = x[mask]
    mean_guess = real.mean(0).expand_as(x)
    assert reconstruction_metrics(x, mean_guess, mask)["r2"] == pytest.approx(0.0, abs=1e-5)


def test_retrieval_on_hand_made_embeddings():
    # two robots, two tasks; embedding = (task, progress) direction -> perfect retrieval
    robot = torch.tensor([0, 0, 0, 1, 1, 1])
    task = torch.tensor([0, 0, 1, 0, 0, 1])
    prog = torch.tensor([0.1, 0.8, 0.5, 0.12, 0.75, 0.55])
    ang = prog + 3 * task
    emb = torch.stack([torch.cos(ang), torch.sin(ang)], -1)
    good = cross_embodiment_retrieval(emb, robot, task, prog)
    assert good["accuracy"] == 1.0 and good["queries"] == 6
    assert good["chance"] == pytest.approx(1 / 3)
    shuffled = emb[
        torch.tensor([0, 1, 2, 5, 3, 4])
    ]  # robot 1's embeddings moved to the wrong windows
    assert cross_embodiment_retrieval(shuffled, robot, task, prog)["accuracy"] == 0.0


def test_linear_probe_separable_vs_random():
    g = torch.Generator().manual_seed(0)
    labels = torch.arange(300) % 3
    feats = torch.nn.functional.one_hot(labels, 3).float() * 3 + 0.1 * torch.randn(
        300, 3, generator=g
    )
    groups = torch.arange(300)
    assert linear_probe(feats, labels, groups, seed=0)["test_accuracy"] > 0.95
    noise = torch.randn(300, 3, generator=g)
    assert linear_probe(noise, labels, groups, seed=0)["test_accuracy"] < 0.6


def test_analyze_windows_writes_report_and_plots(tmp_path, tiny_cfg):
    model = MotifTokenizer(tiny_cfg, 32)
    windows = torch.cat([window_batch(B=12, seed=s) for s in range(3)], 0)
    report = analyze_windows(
        model, windows, tmp_path, robot_names=["panda", "xarm6", "widowxai"], task_names=["A", "B"]
    )
    assert report["windows"] == 36
    assert sum(report["codebook"]["counts"]) == 36 * 16
    assert 1.0 <= report["codebook"]["perplexity"] <= 16
    assert json.loads((tmp_path / "report.json").read_text())["windows"] == 36
    assert (tmp_path / "embeddings_pca.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "codebook_usage.png").read_bytes()[:4] == b"\x89PNG"


def test_constant_dims_have_no_per_dim_r2():
    x = torch.randn(4, 8, 3)
    x[..., 2] = 0.0
    out = reconstruction_metrics(x, x + 0.01, torch.ones(4, 8, dtype=torch.bool))
    assert out["r2_per_dim"][2] is None and out["r2_per_dim"][0] > 0.9
