"""The U-Net DP's diffusers schedulers: the squared-cosine schedule against its closed form, the
forward noising, DDPM / DDIM sampling with an oracle noise predictor, padding dims."""

import math

import pytest
import torch

from motif_rl.baselines.schedulers import ddpm_scheduler, denoise, inference_scheduler

K = 100


def f(t: float) -> float:  # Nichol & Dhariwal's squared cosine, s = 0.008
    return math.cos((t / K + 0.008) / 1.008 * math.pi / 2) ** 2


def test_betas_and_alphas_cumprod_are_the_squared_cosine_closed_form():
    s = ddpm_scheduler(K)
    betas = torch.tensor([min(1 - f(i + 1) / f(i), 0.999) for i in range(K)])
    torch.testing.assert_close(s.betas.double(), betas.double(), atol=1e-6, rtol=0)
    abar = s.alphas_cumprod.double()
    # without the 0.999 cap, prod_{i<=t} (1 - beta_i) telescopes to f(t + 1) / f(0)
    unclipped = torch.tensor([f(t + 1) / f(0) for t in range(K - 1)], dtype=torch.float64)
    torch.testing.assert_close(abar[: K - 1], unclipped, atol=1e-5, rtol=1e-4)
    assert (abar[1:] < abar[:-1]).all() and abar[0] > 0.999 and abar[-1] < 1e-4
    assert s.config.clip_sample and s.config.prediction_type == "epsilon"


def test_add_noise_is_the_closed_form_marginal():
    s = ddpm_scheduler(K)
    a0, eps = torch.rand(4, 16, 3) * 2 - 1, torch.randn(4, 16, 3)
    k = torch.tensor([0, 10, 50, 99])
    ab = s.alphas_cumprod[k].reshape(-1, 1, 1)
    torch.testing.assert_close(s.add_noise(a0, eps, k), ab.sqrt() * a0 + (1 - ab).sqrt() * eps)


def test_samplers_use_the_references_timesteps():
    assert inference_scheduler("ddpm", K, 10).timesteps.tolist() == list(range(99, -1, -1))
    ddim = inference_scheduler("ddim", K, 10)
    assert ddim.timesteps.tolist() == [90, 80, 70, 60, 50, 40, 30, 20, 10, 0]  # "leading"
    assert ddim.config.set_alpha_to_one and ddim.config.steps_offset == 0
    with pytest.raises(ValueError, match="ddpm, ddim"):
        inference_scheduler("euler", K, 10)


@pytest.mark.parametrize("sampler", ["ddpm", "ddim"])
def test_an_oracle_noise_predictor_recovers_the_data_and_padding_stays_zero(sampler):
    g = torch.Generator().manual_seed(0)
    a0 = torch.rand(2, 16, 4, generator=g) * 2 - 1
    dim_mask = torch.tensor([[True, True, True, False], [True, True, False, False]])
    a0 = a0 * dim_mask[:, None, :]
    sch = inference_scheduler(sampler, K, 10)
    abar = sch.alphas_cumprod

    def oracle(x, k):  # the eps that makes x_k consistent with a0
        ab = abar[k].reshape(-1, 1, 1)
        return (x - ab.sqrt() * a0) / (1 - ab).sqrt()

    noise = torch.randn(2, 16, 4, generator=g) * dim_mask[:, None, :]
    x = denoise(oracle, noise, sch, dim_mask, torch.Generator().manual_seed(1))
    torch.testing.assert_close(x, a0, atol=1e-4, rtol=1e-4)
    assert (x[~dim_mask[:, None, :].expand_as(x)] == 0).all()


def test_seeded_ddpm_is_repeatable_and_its_step_noise_matters():
    sch = inference_scheduler("ddpm", K, 10)
    pred = lambda x, k: torch.zeros_like(x)  # noqa: E731
    noise, mask = torch.randn(1, 16, 2), torch.ones(1, 2, dtype=torch.bool)
    a = denoise(pred, noise, sch, mask, torch.Generator().manual_seed(3))
    b = denoise(pred, noise, sch, mask, torch.Generator().manual_seed(3))
    c = denoise(pred, noise, sch, mask, torch.Generator().manual_seed(4))
    torch.testing.assert_close(a, b)
    assert (a - c).abs().max() > 1e-3


def test_ddim_16_of_100_is_the_references_leading_spacing_and_the_others_are_diffusers():
    # real-stanford DP pins diffusers 0.11.1, whose DDIM only spaces "leading": K // N apart
    ts = inference_scheduler("ddim", K, 16).timesteps.tolist()
    assert ts == list(range(90, -1, -6))
    assert inference_scheduler("ddim", K, 16, "leading").timesteps.tolist() == ts  # the default
    ends = {}
    for spacing in ("trailing", "linspace"):
        ts = inference_scheduler("ddim", K, 16, spacing).timesteps.tolist()
        assert len(ts) == 16 and ts == sorted(ts, reverse=True)
        ends[spacing] = (ts[0], ts[1], ts[-1])
    assert ends == {"trailing": (99, 93, 5), "linspace": (99, 92, 0)}
    with pytest.raises(ValueError, match="leading, trailing, linspace"):
        inference_scheduler("ddim", K, 16, "uniform")


def test_ddim_carries_its_initial_noise_into_the_sample_and_ddpm_does_not():
    """Data N(mu, s^2) per element with its exact noise predictor: DDIM (eta = 0) maps the noise
    z to mu + c z (the offset follows z exactly), DDPM's ancestral steps forget z. Why the actor
    must not start every chunk from one noise: DDIM's chunks would all be shifted by c z."""
    mu, s = 0.3, 0.2
    z = torch.randn(256, 16, 1, generator=torch.Generator().manual_seed(0))
    mask = torch.ones(256, 1, dtype=torch.bool)
    corr = {}
    for sampler in ("ddim", "ddpm"):
        sch = inference_scheduler(sampler, K, 16)

        def exact(x, k, abar=sch.alphas_cumprod):  # E[eps | x_k] for x_0 ~ N(mu, s^2)
            ab = abar[k].reshape(-1, 1, 1)
            return (1 - ab).sqrt() * (x - ab.sqrt() * mu) / (ab * s**2 + 1 - ab)

        x = denoise(exact, z, sch, mask, torch.Generator().manual_seed(1))
        assert abs(float(x.mean()) - mu) < 0.03 and abs(float(x.std()) - s) < 0.04
        corr[sampler] = float(torch.corrcoef(torch.stack([(x - mu).flatten(), z.flatten()]))[0, 1])
    assert corr["ddim"] > 0.99 and abs(corr["ddpm"]) < 0.1, corr
