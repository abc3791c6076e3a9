"""The U-Net DP as deployed against what it was trained on: the state normaliser stays bounded
off the demos' range, and the rollout actor conditions on and executes exactly what the
training windows of the same episode hold."""

import math

import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import Categorical, Unbounded
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.baselines import actor as dp_actor
from motif_rl.baselines.actor import GLOBAL_COND, HISTORY_KEY, dp_from_checkpoint, load_dp_actor
from motif_rl.baselines.unet_policy import (
    MIN_POSITION_HALF_RANGE,
    MIN_QUATERNION_HALF_RANGE,
    UNetDiffusionPolicy,
    UNetShapes,
    state_half_range_floor,
)
from motif_rl.checkpoint import load_checkpoint
from motif_rl.data.history import HistoryWindows, history_rows
from motif_rl.data.normalization import EmbodimentNormalizer, observation_stats
from motif_rl.embodiment import get_embodiment, robot_index
from motif_rl.envs.spec import MAX_TASK_ENTITIES
from motif_rl.policy.chunk_noise import chunk_seed
from motif_rl.policy.modules import ActionOutput
from tests.baselines.test_unet_policy import tiny_config, unet_ckpt  # noqa: F401 (fixture)
from tests.policy.conftest import synthetic_sources  # noqa: F401 (fixture)
from tests.rl.fake_batched_env import FakeBatchedPairEnv


def clean_push_states(n: int, g: torch.Generator) -> tuple[torch.Tensor, ...]:
    """What clean PushCube demos show (measured on panda demos): a downward TCP, a cube that
    slides without tilting or yawing (z and rotation move by ~1e-5), a fixed goal."""
    tcp = torch.zeros(n, 7)
    tcp[:, :3] = torch.rand(n, 3, generator=g) * 0.2 + torch.tensor([0.5, -0.1, 0.02])
    tcp[:, 3:] = torch.tensor([0.0, 1.0, 0.0, 0.0]) + 0.01 * torch.randn(n, 4, generator=g)
    tcp[:, 3:] /= tcp[:, 3:].norm(dim=-1, keepdim=True)
    state = torch.zeros(n, 3, 7)
    state[:, 0, :2] = torch.rand(n, 2, generator=g) * 0.2 - 0.1
    state[:, 0, 2] = 0.02 + 1e-5 * torch.rand(n, generator=g)
    state[:, 0, 3:] = torch.tensor([1.0, 0, 0, 0]) + 1e-6 * torch.randn(n, 4, generator=g)
    state[:, 1, :2] = torch.rand(n, 2, generator=g) * 0.2 - 0.1
    state[:, 1, 2] = 1e-3
    state[:, 1, 3:] = torch.tensor([0.7071, 0, 0.7071, 0])
    mask = torch.tensor([[True, True, False]]).expand(n, 3)
    return tcp, state, mask


def test_the_state_normaliser_stays_bounded_when_the_cube_yaws_off_the_demos():
    tcp, state, mask = clean_push_states(500, torch.Generator().manual_seed(0))
    stats = observation_stats(tcp, state, mask, torch.zeros(500, dtype=torch.long), 1)
    policy = UNetDiffusionPolicy(tiny_config(), UNetShapes(2, 2, 1, num_entities=3))
    policy.set_observation_stats(stats)
    low, high = policy.obs_norm.low[0], policy.obs_norm.high[0]
    half = (high - low) / 2
    floor = state_half_range_floor(3)
    assert (half >= floor * 0.999).all()
    torch.testing.assert_close((low + high) / 2, (stats.low[0] + stats.high[0]) / 2)
    # a component that really moves keeps its min-max range (TCP x: 0.2 m wide)
    torch.testing.assert_close(low[0], stats.low[0, 0])
    assert float(half[0]) > MIN_POSITION_HALF_RANGE
    # closed loop: an off-centre push yaws the cube by 30 degrees and lifts it by a millimetre
    # (before the floor its qz was scaled by ~1e6: normalised values of ~1e5)
    yawed = state[:1].clone()
    yawed[0, 0, 2] += 1e-3
    yawed[0, 0, 3:] = torch.tensor([math.cos(math.pi / 12), 0, 0, math.sin(math.pi / 12)])
    flat = torch.cat([tcp[:1], yawed.reshape(1, -1)], dim=-1)
    z = policy.obs_norm.normalize(flat, torch.zeros(1, dtype=torch.long))
    assert z.abs().max() < 1 + math.sin(math.pi / 12) / MIN_QUATERNION_HALF_RANGE, z


def test_narrow_state_stats_are_named_and_a_checkpoint_with_them_warns(unet_ckpt, capsys):  # noqa: F811
    policy = UNetDiffusionPolicy(tiny_config(), UNetShapes(2, 2, 1, num_entities=3))
    tcp, state, mask = clean_push_states(200, torch.Generator().manual_seed(1))
    raw = observation_stats(tcp, state, mask, torch.zeros(200, dtype=torch.long), 1)
    policy.obs_norm.low.copy_(raw.low)  # what set_observation_stats wrote before the floor
    policy.obs_norm.high.copy_(raw.high)
    narrow = policy.narrow_state_components(0)
    assert {"entity0.z", "entity0.qw", "entity0.qz"} <= set(narrow)
    assert "tcp.x" not in narrow and "entity1.z" not in narrow  # wide / exactly constant
    policy.set_observation_stats(EmbodimentNormalizer(raw.low, raw.high))
    assert policy.narrow_state_components(0) == []

    ck = load_checkpoint(unet_ckpt)
    trained, _ = dp_from_checkpoint(ck)
    for robot in ck.manifest["shapes"]["robots"]:
        assert trained.narrow_state_components(ck.robot_table.index(robot)) == []
    assert "warning" not in capsys.readouterr().out
    r = ck.robot_table.index(ck.manifest["shapes"]["robots"][0])
    for name in ("dp.obs_norm", "dp_ema.averaged.obs_norm"):
        low, high = ck.model_state[f"{name}.low"], ck.model_state[f"{name}.high"]
        center = (low[r, 9] + high[r, 9]) / 2  # entity0.z over a 2e-5 m range
        low[r, 9], high[r, 9] = center - 1e-5, center + 1e-5
    dp_from_checkpoint(ck)
    assert "entity0.z" in capsys.readouterr().out


def _episode_obs(col, row: int, robot: str, is_init: bool) -> TensorDict:
    spec = get_embodiment(robot)
    return TensorDict(
        {
            keys.PROPRIO: col[keys.PROPRIO][row : row + 1, : spec.proprio_dim].float(),
            keys.TCP_POSE: col[keys.TCP_POSE][row : row + 1],
            keys.TASK_STATE: col[keys.TASK_STATE][row : row + 1],
            keys.TASK_STATE_MASK: col[keys.TASK_STATE_MASK][row : row + 1],
            keys.ROBOT_ID: col[keys.ROBOT_ID][row : row + 1].reshape(1),
            keys.IS_INIT: torch.tensor([[is_init]]),
        },
        batch_size=[1],
    )


def test_the_actor_replaying_a_demo_sees_and_executes_what_its_training_windows_hold(
    unet_ckpt,  # noqa: F811
    synthetic_sources,  # noqa: F811
    monkeypatch,
):
    """Feed the actor one training episode step by step (history carried, as a rollout does):
    its condition at every step is the training window's of that row, and the action it
    executes at step s is index To - 1 + (s - plan step) of the chunk sampled at the last plan
    (from the noise of chunk_seed(noise_seed, 0, plan step): the fake obs have no episode seed),
    de-normalised as the training targets were normalised."""
    ds = synthetic_sources[0].dataset
    ep = next(e for e in ds.episodes if e.robot == "panda")
    col = {k: ds.data.get(k) for k in ds.data.keys()}
    policy, dcfg = dp_from_checkpoint(load_checkpoint(unet_ckpt))
    To, replan = policy.obs_horizon, 4
    windows = HistoryWindows(ds, 1, obs_horizon=To, pred_horizon=policy.pred_horizon)
    actor = load_dp_actor(unet_ckpt, "panda", sampler="ddim", n_action_steps=replan)
    conds = []
    forward = dp_actor.DPConditioning.forward

    def spy(self, td):
        out = forward(self, td)
        conds.append(out.get(GLOBAL_COND).clone())
        return out

    monkeypatch.setattr(dp_actor.DPConditioning, "forward", spy)
    a_mask = torch.arange(policy.action_dim_max) < get_embodiment("panda").action_dim
    to_robot = ActionOutput("panda", ds.stats.action_normalizer())
    td, chunk = None, None
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for s in range(10):
            row = ep.start + s
            obs = _episode_obs(col, row, "panda", s == 0)
            if td is not None:  # what step_mdp(keep_other=True) carries to the next step
                obs.update(td.exclude(*obs.keys(), keys.ACTION))
            td = actor(obs)
            rows = history_rows(torch.tensor([row]), windows._episode_of_row, To)
            rid = obs[keys.ROBOT_ID]
            proprio = windows.proprio_norm.normalize(col[keys.PROPRIO][rows], rid)
            proprio = proprio * windows.proprio_dim_mask[rid][:, None, :]
            cond = policy.global_cond(
                proprio,
                col[keys.TCP_POSE][rows],
                col[keys.TASK_STATE][rows],
                col[keys.TASK_STATE_MASK][rows],
                rid,
            )
            if s % replan == 0:  # a plan: the actor's condition is this row's window's
                assert len(conds) == s // replan + 1
                torch.testing.assert_close(conds[-1], cond)
                noise = torch.randn(
                    1,
                    policy.pred_horizon,
                    policy.action_dim_max,
                    generator=torch.Generator().manual_seed(chunk_seed(dcfg.noise_seed, 0, s)),
                )
                chunk = policy.sample(cond, noise, a_mask[None], "ddim") * a_mask
                chunk = to_robot(chunk, rid)
            torch.testing.assert_close(td[keys.ACTION][0], chunk[0, To - 1 + s % replan])
            if s == 0:
                hist = td[HISTORY_KEY, keys.PROPRIO][0]
                torch.testing.assert_close(hist[0], hist[1])  # the first observation twice


class _PandaFakeEnv(FakeBatchedPairEnv):
    """The batched fake env with the keys the DP reads (task-state mask, robot id)."""

    def __init__(self, lengths):
        super().__init__(lengths, robot="panda")
        N = len(lengths)
        self.observation_spec[keys.TASK_STATE_MASK] = Categorical(
            2, (N, MAX_TASK_ENTITIES), dtype=torch.bool
        )
        self.observation_spec[keys.ROBOT_ID] = Unbounded((N,), dtype=torch.long)

    def _obs(self, success):
        td = super()._obs(success)
        N = self.batch_size[0]
        td[keys.TASK_STATE_MASK] = torch.tensor([[True, True, False]]).expand(N, 3).clone()
        td[keys.ROBOT_ID] = torch.full((N,), robot_index("panda"))
        return td


def test_the_collector_carries_the_history_and_restarts_it_every_episode(unet_ckpt):  # noqa: F811
    env = TransformedEnv(_PandaFakeEnv([5, 5]), InitTracker())
    collector = Collector(
        env,
        load_dp_actor(unet_ckpt, "panda", sampler="ddim"),
        frames_per_batch=20,
        total_frames=20,
        exploration_type=ExplorationType.DETERMINISTIC,
    )
    try:
        batch = next(iter(collector))  # (2 envs, 10 steps): two episodes of 5 per env
    finally:
        collector.shutdown()
    J = env.base_env.J
    step = batch[keys.PROPRIO][..., J]  # qvel[0] = steps into the episode
    hist = batch[HISTORY_KEY, keys.PROPRIO][..., J]  # (2, 10, To)
    assert step[0].tolist() == [0, 1, 2, 3, 4] * 2
    torch.testing.assert_close(hist[..., 1], step)  # newest last
    expect_prev = torch.tensor([0, 0, 1, 2, 3] * 2, dtype=step.dtype).expand_as(step)
    torch.testing.assert_close(hist[..., 0], expect_prev)  # oldest first, reset at is_init
