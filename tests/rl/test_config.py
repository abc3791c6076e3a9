import pytest

from motif_rl.config.overrides import ConfigError, apply_overrides
from motif_rl.config.residual import ResidualConfig


def test_defaults_are_valid_and_sac_explores_progressively():
    cfg = ResidualConfig()
    assert cfg.algo == "sac" and cfg.progressive_horizon == 5_000
    assert ResidualConfig(algo="ppo").progressive_horizon == 0
    assert cfg.alpha_vector(7) == [0.05] * 7


@pytest.mark.parametrize("alpha", [0.0, -0.5])
def test_alpha_must_be_positive(alpha):
    with pytest.raises(ValueError, match="alpha must be > 0"):
        ResidualConfig(alpha=alpha)


def test_alpha_per_dim_checked():
    with pytest.raises(ValueError, match="alpha_per_dim"):
        ResidualConfig(alpha_per_dim=[0.1, 0.0])
    with pytest.raises(ValueError, match="7-D"):
        ResidualConfig(alpha_per_dim=[0.1, 0.2]).alpha_vector(7)
    assert ResidualConfig(alpha_per_dim=[0.1, 0.2]).alpha_vector(2) == [0.1, 0.2]


def test_unknown_algorithm_is_named():
    with pytest.raises(ValueError, match=r"unknown algorithm algo='td3'.*sac, ppo"):
        ResidualConfig(algo="td3")


def test_ppo_refuses_progressive_exploration_and_random_base():
    with pytest.raises(ValueError, match="off-policy"):
        ResidualConfig(algo="ppo", progressive_steps=100)
    with pytest.raises(ValueError, match="deterministic base"):
        ResidualConfig(policy="random")


def test_dotted_overrides_reach_sections_and_are_validated():
    cfg = apply_overrides(
        ResidualConfig(),
        ["alpha=0.25", "sac.learning_rate=1e-3", "sac.net_arch=[64, 64]", "steps=500"],
    )
    assert (
        cfg.alpha == 0.25
        and cfg.sac.learning_rate == 1e-3
        and cfg.sac.net_arch == [64, 64]
        and cfg.steps == 500
    )
    with pytest.raises(ConfigError, match="alpha must be > 0"):
        apply_overrides(ResidualConfig(), ["alpha=0"])
    with pytest.raises(ConfigError, match="unknown config key 'sac.lr'"):
        apply_overrides(ResidualConfig(), ["sac.lr=1"])


def test_num_envs_is_the_gpu_sim_and_is_refused_without_cuda(monkeypatch):
    import torch

    assert ResidualConfig().num_envs == 1 and ResidualConfig().eval_num_envs == 1
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(
        ValueError,
        match=r"num_envs=256 runs ManiSkill's GPU-parallel sim \(physx_cuda\), which needs CUDA"
        r".*use num_envs=1 and workers=N",
    ):
        ResidualConfig(num_envs=256)
    with pytest.raises(
        ValueError, match=r"eval_num_envs=50 runs ManiSkill's GPU-parallel sim.*use eval_num_envs=1"
    ):
        ResidualConfig(eval_num_envs=50)
    with pytest.raises(ConfigError, match="needs CUDA"):
        apply_overrides(ResidualConfig(), ["num_envs=256"])
    for bad in ({"num_envs": 0}, {"eval_num_envs": 0}):
        with pytest.raises(ValueError, match="must be >= 1"):
            ResidualConfig(**bad)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    cfg = apply_overrides(ResidualConfig(), ["num_envs=256", "eval_num_envs=50"])
    assert (cfg.num_envs, cfg.eval_num_envs) == (256, 50) and cfg.pair_identity()["num_envs"] == 256
    with pytest.raises(ValueError, match="workers=2 is the CPU path"):
        ResidualConfig(num_envs=4, workers=2)
