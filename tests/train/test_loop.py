"""``motif_rl.train.loop.fit`` on a toy regression: resume, hooks, logging, the NaN guard."""

import csv

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from motif_rl.checkpoint import CheckpointManager, load_state_checked
from motif_rl.config.train import TrainConfig
from motif_rl.distributed.context import DistContext
from motif_rl.rng import seed_everything
from motif_rl.train.loop import NonFiniteLossError, fit
from motif_rl.train.schedule import warmup_cosine_scheduler
from motif_rl.train.setup import StageRun


class Source:
    """y = x @ w_true + noise; ``sample`` draws from the loop's generator."""

    num_windows = 64

    def __init__(self, nan_after: int | None = None):
        self.w = torch.tensor([[1.0], [-2.0], [0.5]])
        self.calls, self.nan_after = 0, nan_after

    def sample(self, batch_size, generator):
        self.calls += 1
        x = torch.randn(batch_size, 3, generator=generator)
        y = x @ self.w + 0.01 * torch.randn(batch_size, 1, generator=generator)
        if self.nan_after is not None and self.calls > self.nan_after:
            y = y * float("nan")
        return TensorDict({"x": x, "y": y}, batch_size=[batch_size])


class TwoTermLoss(nn.Module):
    """loss_mse + a small weight penalty (two loss_* terms) and a logged non-loss scalar."""

    def __init__(self):
        super().__init__()
        self.net = nn.Linear(3, 1)

    def forward(self, td):
        err = self.net(td["x"]) - td["y"]
        return TensorDict(
            {
                "loss_mse": err.pow(2).mean(),
                "loss_l2": 1e-3 * self.net.weight.pow(2).sum(),
                "abs_err": err.abs().mean().detach(),
            },
            batch_size=[],
        )


def run(out, steps, resume=False, nan_after=None, max_steps=0, hooks=None):
    torch.manual_seed(0)
    tcfg = TrainConfig(
        batch_size=8,
        epochs=steps // 8,
        max_steps=max_steps,
        lr=0.1,
        log_every=2,
        val_every=4,
        checkpoint_every=4,
        num_threads=1,
    )
    generator = seed_everything(0)
    model = TwoTermLoss()
    optimizer = torch.optim.AdamW(model.parameters(), lr=tcfg.lr)
    scheduler = warmup_cosine_scheduler(optimizer, steps, tcfg.warmup_ratio)
    ckpts = CheckpointManager(out, keep=2)
    config = {"toy": {"train": {"max_steps": max_steps}}, "device": "cpu"}
    src = Source(nan_after)

    def save(step, train_state):
        return ckpts.save(
            step,
            config=config,
            model_state={f"toy.{k}": v for k, v in model.state_dict().items()},
            normalization={},
            manifest={"stage": "toy"},
            train_state=train_state,
        )

    hooks = hooks or {}
    run = StageRun(
        "toy",
        "toy",
        tcfg,
        seed=0,
        resume=resume,
        progress=False,
        dist_ctx=DistContext(device=torch.device("cpu")),
        ckpts=ckpts,
        optimizer=optimizer,
        scheduler=scheduler,
        total_steps=min(steps, max_steps) if max_steps else steps,
    )
    final = fit(
        run,
        loss_module=model,
        sources=(src, src),
        config=config,
        generator=generator,
        save=save,
        load_weights=lambda ckpt, path: load_state_checked(
            model, ckpt.submodule_state("toy"), "toy", path
        ),
        validate=lambda: {"val/abs_err": 0.0},
        **hooks,
    )
    return final, model


def test_resume_continues_bit_exactly(tmp_path):
    final, straight = run(tmp_path / "a", 16)
    assert final.name == "step_00000016"
    run(tmp_path / "b", 16, max_steps=8)
    final_b, resumed = run(tmp_path / "b", 16, resume=True)
    assert final_b.name == "step_00000016"
    for p, q in zip(straight.parameters(), resumed.parameters()):
        assert torch.equal(p, q)


def test_the_loss_goes_down_and_every_term_is_logged(tmp_path):
    calls = []
    run(tmp_path / "a", 32, hooks={"after_step": lambda: calls.append(1), "prepare": lambda b: b})
    assert len(calls) == 32
    with open(tmp_path / "a" / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    series = {}
    for r in rows:
        series.setdefault(r["name"], []).append(float(r["value"]))
    assert {
        "train/loss_mse",
        "train/loss_l2",
        "train/loss_total",
        "train/abs_err",
        "train/grad_norm",
        "train/lr",
        "val/abs_err",
    } <= set(series)
    assert series["train/loss_mse"][-1] < 0.5 * series["train/loss_mse"][0]


def test_a_nan_loss_names_the_term_and_keeps_the_last_checkpoint(tmp_path):
    with pytest.raises(
        NonFiniteLossError,
        match=r"non-finite at step 5 \(non-finite: loss_mse, abs_err\).*step_00000004"
        r".*lower toy\.train\.lr",
    ):
        run(tmp_path / "a", 16, nan_after=5)
    assert CheckpointManager(tmp_path / "a").latest().name == "step_00000004"
