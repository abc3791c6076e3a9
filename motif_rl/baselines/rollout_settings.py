"""Test-time settings of a Diffusion Policy baseline: the rollout knobs that may change without
retraining (``motif-rl eval --policy DP_CKPT baseline_dp.sampler=ddpm``).

    key                          loader keyword   valid values
    baseline_dp.sampler          sampler          ddpm | ddim
    baseline_dp.ddim_steps       ddim_steps       1 .. num_train_steps (the checkpoint's K); with
                                                  sampler ddim only (DDPM always runs all K)
    baseline_dp.n_action_steps   n_action_steps   1 .. the chunk's executable actions: U-Net
                                                  H - To + 1 (chunk[To-1:] is a_t ..), transformer
                                                  H_a
    baseline_dp.noise_seed       noise_seed       an integer >= 0 (the noise of DETERMINISTIC
                                                  rollouts; the U-Net's differs per chunk:
                                                  policy.chunk_noise)

Every other ``baseline_dp.*`` key shapes or trains the weights (arch, horizons, U-Net layout,
num_train_steps, EMA, train): refused. ``load_dp_actor`` takes the keywords and applies them with
:func:`with_rollout_settings`; ``motif_rl.eval.policies`` picks this module for checkpoints of
stage ``diffusion_policy`` (``motif_rl.policy.rollout_settings`` is the MOTIF policy's).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from motif_rl.config.diffusion_policy import DiffusionPolicyConfig
from motif_rl.config.overrides import ConfigError
from motif_rl.config.rollout_settings import RolloutSettings

# dotted config key -> the loader keyword it is passed as
ROLLOUT_KEYS: dict[str, str] = {
    "baseline_dp.sampler": "sampler",
    "baseline_dp.ddim_steps": "ddim_steps",
    "baseline_dp.n_action_steps": "n_action_steps",
    "baseline_dp.noise_seed": "noise_seed",
}
SETTINGS = RolloutSettings(
    DiffusionPolicyConfig,
    "baseline_dp",
    ROLLOUT_KEYS,
    of="the Diffusion Policy baseline",
    retrain="the baseline",
)
# typed, sorted dotted settings: parse_rollout_settings(["baseline_dp.sampler=ddpm"]) ->
# {"baseline_dp.sampler": "ddpm"}; check_rollout_settings({...}) the same for a dict;
# rollout_kwargs({...}) -> the loader keywords (motif_rl.config.rollout_settings)
allowed_keys_text = SETTINGS.allowed_keys_text
check_rollout_key = SETTINGS.check_key
parse_rollout_settings = SETTINGS.parse
check_rollout_settings = SETTINGS.check
rollout_kwargs = SETTINGS.kwargs


def saved_config(config: Mapping[str, Any]) -> DiffusionPolicyConfig:
    """The ``baseline_dp`` config of a DP checkpoint's ``config.json`` (as a dict)."""
    from motif_rl.baselines.actor import saved_dp_config  # it imports this module

    return saved_dp_config(config)


def executable_actions(dcfg: DiffusionPolicyConfig, action_horizon: int) -> int:
    """Actions of one predicted chunk the actor can execute before it must re-plan: the U-Net's
    chunk covers t-To+1 .. t+H-To and is executed from index To - 1 (a_t; ManiSkill
    ``train.py`` ``get_action``), so H - To + 1; the transformer's chunk starts at t, so its
    ``action_horizon`` (the manifest's ``shapes.action_horizon``, H_a)."""
    if dcfg.arch == "unet":
        return dcfg.pred_horizon - dcfg.obs_horizon + 1
    return action_horizon


def with_rollout_settings(
    dcfg: DiffusionPolicyConfig,
    action_horizon: int,
    *,
    sampler: str | None = None,
    ddim_steps: int | None = None,
    n_action_steps: int | None = None,
    noise_seed: int | None = None,
) -> DiffusionPolicyConfig:
    """A copy of a checkpoint's ``baseline_dp`` config with the given settings (None: the
    checkpoint's), validated against it: ConfigError naming the key and its valid values.
    action_horizon: the manifest's ``shapes.action_horizon`` (bounds the transformer's
    n_action_steps; the U-Net's bound is its own H - To + 1)."""
    values = SETTINGS.given(
        sampler=sampler, ddim_steps=ddim_steps, n_action_steps=n_action_steps, noise_seed=noise_seed
    )
    steps = values.get("baseline_dp.n_action_steps")
    most = executable_actions(dcfg, action_horizon)
    if steps is not None and not 1 <= steps <= most:
        where = (
            f"pred_horizon - obs_horizon + 1 = {dcfg.pred_horizon} - {dcfg.obs_horizon} + 1: the "
            "executed actions start at index obs_horizon - 1 of the predicted chunk"
            if dcfg.arch == "unet"
            else "the checkpoint's action horizon H_a"
        )
        raise ConfigError(
            f"baseline_dp.n_action_steps={steps} is out of range: it must be in [1, {most}] "
            f"({where})"
        )
    ddim = values.get("baseline_dp.ddim_steps")
    if ddim is not None and not 1 <= ddim <= dcfg.num_train_steps:
        raise ConfigError(
            f"baseline_dp.ddim_steps={ddim} is out of range: it must be in "
            f"[1, num_train_steps={dcfg.num_train_steps}] (the checkpoint's DDPM steps)"
        )
    seed = values.get("baseline_dp.noise_seed")
    if seed is not None and seed < 0:
        raise ConfigError(f"baseline_dp.noise_seed={seed} is out of range: it must be >= 0")
    out = SETTINGS.replace(dcfg, values)  # re-runs DiffusionPolicyConfig.__post_init__
    if ddim is not None and out.sampler != "ddim":
        whose = "given" if "baseline_dp.sampler" in values else "the checkpoint's"
        raise ConfigError(
            f"baseline_dp.ddim_steps={ddim} has no effect with baseline_dp.sampler={out.sampler} "
            f"({whose}; DDPM always runs all num_train_steps={dcfg.num_train_steps} steps): add "
            "baseline_dp.sampler=ddim, or drop it"
        )
    return out
