"""Diffusion Policy baseline, transformer variant (``baseline_dp.arch=transformer``): schedule,
samplers with an oracle, 2-step training, the actor. The U-Net DP: test_unet_*.py."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.baselines.actor import load_dp_actor
from motif_rl.baselines.diffusion_policy import NoiseSchedule
from motif_rl.checkpoint import CheckpointError, load_checkpoint
from motif_rl.config import DiffusionPolicyConfig, TrainConfig, load_recipe
from motif_rl.policy.projectors import UnknownRobotError
from motif_rl.train.diffusion_policy import train_diffusion_policy
from tests.policy.conftest import H_A, synthetic_sources  # noqa: F401 (fixture)
from tests.policy.test_actor import obs


def test_schedule_is_squared_cosine_and_noising_is_variance_preserving():
    s = NoiseSchedule(100)
    ab = s.alphas_cumprod
    assert ab.shape == (100,) and (ab[1:] < ab[:-1]).all() and ab[0] > 0.999 and ab[-1] < 1e-3
    a0, eps = torch.zeros(4, 2, 3), torch.ones(4, 2, 3)
    k = torch.tensor([0, 10, 50, 99])
    x = s.add_noise(a0, eps, k)
    torch.testing.assert_close(x[:, 0, 0], (1 - ab[k]).sqrt())


@pytest.mark.parametrize("sampler", ["ddpm", "ddim"])
def test_samplers_recover_the_data_with_an_oracle_noise_predictor(sampler):
    s = NoiseSchedule(100)
    g = torch.Generator().manual_seed(0)
    a0 = torch.rand(2, 16, 8, generator=g) * 2 - 1
    x = torch.randn(2, 16, 8, generator=g)

    def oracle(x, k):  # the eps that makes x_k consistent with a0
        ab = s.alphas_cumprod[k]
        return (x - ab.sqrt() * a0) / (1 - ab).sqrt()

    if sampler == "ddpm":
        for k in reversed(range(100)):
            x = s.ddpm_step(oracle(x, k), k, x, None)
    else:
        ks = torch.linspace(99, 0, 10).round().long().tolist()
        for i, k in enumerate(ks):
            x = s.ddim_step(oracle(x, k), k, ks[i + 1] if i + 1 < len(ks) else -1, x)
    torch.testing.assert_close(x, a0, atol=1e-4, rtol=1e-4)


def _tiny(**kw):
    return DiffusionPolicyConfig(
        arch="transformer",
        hidden_size=16,
        num_layers=1,
        num_heads=2,
        dropout=0.0,
        ddim_steps=4,
        train=TrainConfig(batch_size=8, max_steps=2, log_every=1, val_batches=1, num_threads=1),
        **kw,
    )


@pytest.fixture(scope="module")
def dp_ckpt(tmp_path_factory, synthetic_sources):  # noqa: F811
    return train_diffusion_policy(
        load_recipe("cpu"),
        _tiny(),
        tmp_path_factory.mktemp("dp"),
        sources=synthetic_sources,
        progress=False,
    )


def test_two_step_training_and_checkpoint(dp_ckpt):
    ck = load_checkpoint(dp_ckpt, with_train_state=True)
    assert ck.manifest["stage"] == "diffusion_policy" and ck.train_state["step"] == 2
    assert ck.config["baseline_dp"]["num_train_steps"] == 100
    names = {
        line.split(",")[1]
        for line in (dp_ckpt.parent.parent / "metrics.csv").read_text().splitlines()[1:]
    }
    assert {"train/loss_diffusion", "val/loss_diffusion"} <= names


@pytest.mark.parametrize("sampler", ["ddpm", "ddim"])
def test_actor_executes_chunks_and_repeats_when_deterministic(dp_ckpt, sampler):
    actor = load_dp_actor(dp_ckpt, "widowxai", sampler=sampler)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a = actor(obs("widowxai", B=2))
        b = actor(obs("widowxai", B=2))
    assert a[keys.POLICY_ACTION_CHUNK].shape == (2, H_A, 7) and a[keys.ACTION].shape == (2, 7)
    torch.testing.assert_close(a[keys.POLICY_ACTION_CHUNK], b[keys.POLICY_ACTION_CHUNK])
    assert torch.isfinite(a[keys.ACTION]).all()


def test_dp_bad_input(dp_ckpt, tmp_path):
    with pytest.raises(UnknownRobotError, match="knows panda, xarm6, widowxai"):
        load_dp_actor(dp_ckpt, "ur5")
    with pytest.raises(CheckpointError, match="not a Diffusion Policy"):
        from motif_rl.checkpoint import save_checkpoint

        save_checkpoint(
            tmp_path / "c",
            config={},
            model_state={"x": torch.zeros(1)},
            normalization={},
            manifest={"stage": "policy"},
        )
        load_dp_actor(tmp_path / "c", "panda")
