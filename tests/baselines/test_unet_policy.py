"""The U-Net Diffusion Policy: it fits a tiny synthetic task, trains through the shared loop
(EMA + history windows + checkpoint), and acts as a chunked actor with an observation history."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.baselines.actor import HISTORY_KEY, dp_from_checkpoint, load_dp_actor
from motif_rl.baselines.diffusion_policy import DiffusionLoss
from motif_rl.baselines.unet_policy import UNetDiffusionPolicy, UNetShapes
from motif_rl.checkpoint import load_checkpoint
from motif_rl.config import DiffusionPolicyConfig, TrainConfig, load_recipe
from motif_rl.config.diffusion_policy import UNetConfig
from motif_rl.data.history import HISTORY
from motif_rl.train.diffusion_policy import train_diffusion_policy
from tests.policy.conftest import synthetic_sources  # noqa: F401 (fixture)
from tests.policy.test_actor import obs


def tiny_config(**kw) -> DiffusionPolicyConfig:
    base = dict(
        unet=UNetConfig(down_dims=[32, 64], diffusion_step_embed_dim=32, n_groups=8),
        ddim_steps=10,
        train=TrainConfig(batch_size=8, max_steps=3, log_every=1, val_batches=1, num_threads=1),
    )
    return DiffusionPolicyConfig(**{**base, **kw})


def toy_batch(B: int, g: torch.Generator) -> TensorDict:
    """One robot, 1 real action dim of 2: the chunk is a ramp set by the observation,
    a_h = x * (h - 7.5) / 7.5, x = proprio[0] of the newest step ~ U[-1, 1]."""
    x = torch.rand(B, generator=g) * 2 - 1
    proprio = torch.zeros(B, 2, 2)
    proprio[:, 1, 0] = x
    proprio[:, 0, 0] = x - 0.1  # the older step (history is part of the condition)
    ramp = (torch.arange(16) - 7.5) / 7.5
    chunk = torch.zeros(B, 16, 2)
    chunk[:, :, 0] = x[:, None] * ramp
    dp = TensorDict(
        {
            keys.PROPRIO: proprio,
            keys.TCP_POSE: torch.zeros(B, 2, 7),
            keys.TASK_STATE: torch.zeros(B, 2, 1, 7),
            keys.TASK_STATE_MASK: torch.zeros(B, 2, 1, dtype=torch.bool),
            keys.ACTION_CHUNK: chunk,
        },
        batch_size=[B],
    )
    return TensorDict(
        {
            HISTORY: dp,
            keys.ACTION_DIM_MASK: torch.tensor([[True, False]]).expand(B, 2),
            keys.ROBOT_ID: torch.zeros(B, dtype=torch.long),
        },
        batch_size=[B],
    )


def test_a_few_hundred_steps_fit_a_synthetic_task():
    torch.manual_seed(0)
    torch.set_num_threads(1)
    policy = UNetDiffusionPolicy(tiny_config(), UNetShapes(2, 2, 1, num_entities=1))
    loss_module = DiffusionLoss(policy)
    opt = torch.optim.AdamW(policy.parameters(), lr=2e-3, weight_decay=1e-6)
    g = torch.Generator().manual_seed(0)
    losses = []
    for _ in range(400):
        loss = loss_module(toy_batch(64, g))["loss_diffusion"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert sum(losses[:20]) / 20 > 0.5 and sum(losses[-50:]) / 50 < 0.1, (losses[:5], losses[-5:])
    test = toy_batch(32, torch.Generator().manual_seed(99))
    h = test[HISTORY]
    cond = policy.global_cond(
        h[keys.PROPRIO],
        h[keys.TCP_POSE],
        h[keys.TASK_STATE],
        h[keys.TASK_STATE_MASK],
        test[keys.ROBOT_ID],
    )
    noise = torch.randn(32, 16, 2, generator=torch.Generator().manual_seed(1))
    mask = test[keys.ACTION_DIM_MASK]
    for sampler in ("ddim", "ddpm"):
        out = policy.sample(cond, noise, mask, sampler, generator=torch.Generator().manual_seed(2))
        target = h[keys.ACTION_CHUNK][..., 0]
        err = (out[..., 0] - target).pow(2).mean()
        # 10 x below the zero chunk's error (the target's power, 0.16); measured 0.008 / 0.003
        assert err < 0.1 * target.pow(2).mean(), (sampler, float(err))
        assert (out[..., 1] == 0).all()  # the padding dim stays at zero


@pytest.fixture(scope="module")
def unet_ckpt(tmp_path_factory, synthetic_sources):  # noqa: F811
    return train_diffusion_policy(
        load_recipe("cpu"),
        tiny_config(),
        tmp_path_factory.mktemp("unet"),
        sources=synthetic_sources,
        progress=False,
    )


def test_training_writes_the_ema_and_the_observation_stats(unet_ckpt):
    ck = load_checkpoint(unet_ckpt, with_train_state=True)
    assert ck.manifest["stage"] == "diffusion_policy" and ck.train_state["step"] == 3
    assert (
        ck.manifest["shapes"]["action_horizon"] == 16 and ck.manifest["shapes"]["obs_horizon"] == 2
    )
    assert ck.config["baseline_dp"]["arch"] == "unet"
    state = ck.model_state
    assert int(state["dp_ema.num_updates"]) == 3
    raw, avg = (
        state["dp.unet.final_conv.1.weight"],
        state["dp_ema.averaged.unet.final_conv.1.weight"],
    )
    assert not torch.equal(raw, avg)  # the average lags the raw weights
    low, high = state["dp.obs_norm.low"], state["dp.obs_norm.high"]
    assert low.shape == (3, 7 + 7 * 3) and (high > low).any() and (low != -1).any()
    torch.testing.assert_close(state["dp_ema.averaged.obs_norm.low"], low)
    names = {
        line.split(",")[1]
        for line in (unet_ckpt.parent.parent / "metrics.csv").read_text().splitlines()[1:]
    }
    assert {"train/loss_diffusion", "val/loss_diffusion", "val/ema_loss_diffusion"} <= names
    ema_policy, _ = dp_from_checkpoint(ck)
    raw_policy, _ = dp_from_checkpoint(ck, weights="raw")
    torch.testing.assert_close(ema_policy.unet.final_conv[1].weight, avg)
    torch.testing.assert_close(raw_policy.unet.final_conv[1].weight, raw)


def test_resume_continues_the_ema(unet_ckpt, synthetic_sources, tmp_path):  # noqa: F811
    cfg = load_recipe("cpu")
    straight = train_diffusion_policy(
        cfg,
        tiny_config(train=_train(4)),
        tmp_path / "a",
        sources=synthetic_sources,
        progress=False,
    )
    train_diffusion_policy(
        cfg,
        tiny_config(train=_train(2)),
        tmp_path / "b",
        sources=synthetic_sources,
        progress=False,
    )
    resumed = train_diffusion_policy(
        cfg,
        tiny_config(train=_train(4)),
        tmp_path / "b",
        resume=True,
        sources=synthetic_sources,
        progress=False,
    )
    a, b = load_checkpoint(straight).model_state, load_checkpoint(resumed).model_state
    assert int(b["dp_ema.num_updates"]) == 4
    for k in ("dp.unet.final_conv.1.weight", "dp_ema.averaged.unet.final_conv.1.weight"):
        torch.testing.assert_close(a[k], b[k])


def _train(steps: int) -> TrainConfig:
    return TrainConfig(
        batch_size=8,
        max_steps=steps,
        epochs=1,
        checkpoint_every=2,
        log_every=1,
        val_batches=1,
        num_threads=1,
    )


@pytest.mark.parametrize("sampler", ["ddpm", "ddim"])
def test_actor_executes_the_chunk_from_t_and_repeats_when_deterministic(unet_ckpt, sampler):
    actor = load_dp_actor(unet_ckpt, "widowxai", sampler=sampler)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a = actor(obs("widowxai", B=2))
        b = actor(obs("widowxai", B=2))
    assert a[keys.POLICY_ACTION_CHUNK].shape == (2, 15, 7) and a[keys.ACTION].shape == (2, 7)
    torch.testing.assert_close(a[keys.POLICY_ACTION_CHUNK], b[keys.POLICY_ACTION_CHUNK])
    torch.testing.assert_close(a[keys.ACTION], a[keys.POLICY_ACTION_CHUNK][:, 0])
    assert torch.isfinite(a[keys.ACTION]).all()


def test_the_history_shifts_every_step_and_restarts_at_is_init(unet_ckpt):
    actor = load_dp_actor(unet_ckpt, "panda", sampler="ddim", n_action_steps=2)
    td = obs("panda", B=2)
    seen, chunks = [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for step in range(4):
            td.set(keys.PROPRIO, torch.full_like(td[keys.PROPRIO], float(step)))
            td.set(keys.IS_INIT, torch.tensor([[step == 0], [step in (0, 3)]]))
            td = actor(td)
            seen.append(td[HISTORY_KEY, keys.PROPRIO][:, :, 0].tolist())
            chunks.append(td[keys.POLICY_ACTION_CHUNK].clone())
    assert seen[0] == [[0, 0], [0, 0]]  # a new episode: the first observation twice
    assert seen[2] == [[1, 2], [1, 2]]
    assert seen[3] == [[2, 3], [3, 3]]  # env 1 was reset at step 3
    # replanning every 2 steps: the chunk of step 2 comes from the history [1, 2]
    assert not torch.equal(chunks[2][0], chunks[0][0]) and torch.equal(chunks[1], chunks[0])


def test_a_single_served_observation_stands_for_the_whole_history(unet_ckpt):
    actor = load_dp_actor(unet_ckpt, "panda", sampler="ddim")
    inner = actor.actor  # what `motif-rl serve` runs: no history key in its input
    assert HISTORY_KEY not in {k[0] if isinstance(k, tuple) else k for k in inner.in_keys}
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        served = inner(obs("panda", B=1))[keys.POLICY_ACTION_CHUNK]
        acted = actor(obs("panda", B=1))[keys.POLICY_ACTION_CHUNK]
    torch.testing.assert_close(served, acted)
