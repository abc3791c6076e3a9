"""BatchedResidualVecEnv (the GPU-sim path, num_envs > 1) on a fake batched env: no simulator,
no GPU needed.

Shapes, per-row residuals, auto-reset bookkeeping as SB3 expects it (terminal_observation,
TimeLimit.truncated), training seeds, the chunk queue restarting only in rows that reset,
zero residual == the base actor == a plain torchrl rollout, and SB3 SAC/PPO through train_residual.
"""

import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import VecMonitor
from tensordict.nn import TensorDictModule
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.modules.tensordict_module.actors import MultiStepActorWrapper

from motif_rl import keys
from motif_rl.config.residual import PPOSection, ResidualConfig, SACSection
from motif_rl.eval.policies import hold_policy
from motif_rl.rl.vec_env import BatchedResidualVecEnv
from motif_rl.seeds import EVAL_SEED_OFFSET
from tests.rl.fake_batched_env import FakeBatchedPairEnv

ROBOT, TASK = "widowxai", "PushCube"
J, A = 8, 7  # widowxai: 8 joints, 7-D actions
D = 2 * J + 7 + 7 * 2 + A  # proprio | tcp | 2 PushCube entities | base action (no chunk phase)


class _RampChunk(torch.nn.Module):
    """proprio (B, 2J) -> a chunk (B, H, A): the hold action plus 0.01 * k at chunk step k (the
    queue position shows)."""

    def __init__(self, horizon):
        super().__init__()
        self.hold, self.horizon = hold_policy(ROBOT).module, horizon

    def forward(self, proprio):
        ramp = 0.01 * torch.arange(self.horizon, dtype=proprio.dtype)[:, None]
        return self.hold(proprio).unsqueeze(-2) + ramp


def _actor(chunked, horizon=4, replan=4):
    if not chunked:
        return hold_policy(ROBOT)
    inner = TensorDictModule(
        _RampChunk(horizon), in_keys=[keys.PROPRIO], out_keys=[keys.POLICY_ACTION_CHUNK]
    )
    return MultiStepActorWrapper(
        inner,
        n_steps=horizon,
        action_keys=[keys.ACTION],
        chunk_keys=[keys.POLICY_ACTION_CHUNK],
        replan_interval=replan,
    )


def _vec(lengths, *, success_at=None, ignore_terminations=True, actor=None, alpha=0.1):
    fake = FakeBatchedPairEnv(
        lengths, success_at=success_at, ignore_terminations=ignore_terminations
    )
    vec = BatchedResidualVecEnv(ROBOT, TASK, "hold", env=fake, actor=actor, alpha=alpha)
    return vec, fake


def _zeros(n):
    return np.zeros((n, A), dtype=np.float32)


def test_spaces_shapes_and_the_observation_layout():
    vec, _ = _vec([3, 5, 4])
    vec.seed(0)
    obs = vec.reset()
    assert (
        vec.num_envs == 3 and vec.observation_space.shape == (D,) and vec.action_space.shape == (A,)
    )
    assert obs.shape == (3, D) and obs.dtype == np.float32
    normalized_base = vec.residual_action.normalize(torch.as_tensor(vec.base_action)).numpy()
    np.testing.assert_array_equal(obs[:, D - A :], normalized_base.astype(np.float32))
    obs, reward, done, infos = vec.step(_zeros(3))
    assert obs.shape == (3, D) and reward.shape == (3,) and reward.dtype == np.float32
    assert done.shape == (3,) and done.dtype == bool and len(infos) == 3
    assert (
        vec.get_attr("layout", [0])[0] is vec.layout and len(vec.get_attr("residual_action")) == 3
    )
    assert vec.env_is_wrapped(VecMonitor) == [False] * 3


@pytest.mark.parametrize("chunked", [False, True], ids=["per-step base", "chunking base"])
def test_zero_residual_reproduces_the_base_actor_and_a_torchrl_rollout(chunked):
    lengths, steps = [3, 5, 4, 7], 12  # rows finish at different steps: partial resets
    vec, fake = _vec(lengths, actor=_actor(chunked))
    vec.seed(0)
    vec.reset()
    for _ in range(steps):
        proposed = vec.base_action.copy()
        vec.step(_zeros(4))
        assert np.array_equal(vec.last_action, proposed)
    # the same rows stepped by torchrl with the base actor alone (its own partial resets and
    # chunk queues)
    ref = TransformedEnv(FakeBatchedPairEnv(lengths), InitTracker())
    with torch.no_grad():
        td = ref.rollout(steps, _actor(chunked), break_when_any_done=False)
    np.testing.assert_array_equal(torch.stack(fake.executed, 1).numpy(), td[keys.ACTION].numpy())


def test_a_finished_row_resets_alone_and_hands_sb3_its_terminal_observation():
    vec, fake = _vec([2, 3, 3])
    vec.seed(0)
    vec.reset()

    def steps(o):  # qvel[0]: steps into the episode
        return o[..., J].tolist()

    def episode(o):  # qvel[2]: episodes begun in the row
        return o[..., J + 2].tolist()

    obs, _, done, infos = vec.step(_zeros(3))
    assert (
        not done.any()
        and steps(obs) == [1, 1, 1]
        and not any("terminal_observation" in i for i in infos)
    )
    obs, _, done, infos = vec.step(_zeros(3))  # row 0 reaches its time limit
    assert done.tolist() == [True, False, False]
    final = infos[0]["terminal_observation"]
    assert final.shape == (D,) and final.dtype == np.float32
    assert (
        steps(final) == 2 and episode(final) == 1
    )  # the last observation of row 0's first episode ...
    assert steps(obs) == [0, 2, 2] and episode(obs) == [
        2,
        1,
        1,
    ]  # ... while obs holds its new episode; the others went on
    assert infos[0]["TimeLimit.truncated"] and "is_success" in infos[0]
    assert not infos[1]["TimeLimit.truncated"] and "terminal_observation" not in infos[1]
    assert fake.resets[-1] == ([0], None)  # a partial reset of row 0 only, unseeded
    obs, _, done, infos = vec.step(_zeros(3))
    assert done.tolist() == [False, True, True] and fake.resets[-1] == ([1, 2], None)
    assert [steps(infos[i]["terminal_observation"]) for i in (1, 2)] == [3, 3] and steps(obs) == [
        1,
        0,
        0,
    ]


def test_full_resets_draw_training_seeds_below_the_evaluation_seeds():
    vec, fake = _vec([2, 2])
    vec.seed(7)
    vec.reset()
    rows, first = fake.resets[-1]
    assert rows == [0, 1] and 0 <= first and first + 1 < EVAL_SEED_OFFSET
    vec.step(_zeros(2))
    vec.step(_zeros(2))  # both rows end together: a full reset, seeded afresh
    rows, second = fake.resets[-1]
    assert (
        rows == [0, 1] and second is not None and second != first and second + 1 < EVAL_SEED_OFFSET
    )
    again, fake_again = _vec([2, 2])
    again.seed(7)
    again.reset()
    assert fake_again.resets[-1] == ([0, 1], first)  # the seed fixes the stream


def test_success_terminates_a_row_only_without_ignore_terminations():
    vec, _ = _vec([5, 5], success_at=[2, None], ignore_terminations=False)
    vec.reset()
    vec.step(_zeros(2))
    _, _, done, infos = vec.step(_zeros(2))
    assert done.tolist() == [True, False]
    assert (
        not infos[0]["TimeLimit.truncated"]
        and infos[0]["is_success"]
        and "terminal_observation" in infos[0]
    )
    vec, _ = _vec([5, 5], success_at=[2, None], ignore_terminations=True)
    vec.reset()
    vec.step(_zeros(2))
    _, _, done, infos = vec.step(_zeros(2))
    assert not done.any() and infos[0]["success"] and not infos[1]["success"]


def test_the_chunk_queue_restarts_only_in_the_rows_that_reset():
    vec, _ = _vec([3, 6], actor=_actor(True, horizon=4, replan=4))
    assert vec.layout.phase and vec.observation_space.shape == (D + 1,)
    obs = vec.reset()
    phases, finals = [obs[:, -1].tolist()], []
    for _ in range(6):
        obs, _, _, infos = vec.step(_zeros(2))
        phases.append(obs[:, -1].tolist())
        finals += [
            (i, float(info["terminal_observation"][-1]))
            for i, info in enumerate(infos)
            if "terminal_observation" in info
        ]
    # row 0: 3-step episodes, a fresh chunk with each; row 1 keeps its 4-step cycle until its own
    # reset at step 6
    assert [p[0] for p in phases] == [0.0, 0.25, 0.5, 0.0, 0.25, 0.5, 0.0]
    assert [p[1] for p in phases] == [0.0, 0.25, 0.5, 0.75, 0.0, 0.25, 0.0]
    assert finals == [
        (0, 0.75),
        (0, 0.75),
        (1, 0.5),
    ]  # terminal observations continue the old chunk


def test_the_residual_is_added_row_by_row_within_alpha():
    alpha = [0.05, 0.1, 0.2, 0.1, 0.1, 0.1, 0.3]
    vec, _ = _vec([5, 5, 5], alpha=alpha)
    vec.reset()
    base = vec.base_action.copy()
    r = _zeros(3)
    r[0], r[1] = 1.0, -0.5  # row 2 keeps the base action
    vec.step(r)
    rs = vec.residual_action
    step = (rs.alpha * (rs.high - rs.low) / 2).numpy()
    np.testing.assert_allclose(vec.last_action[0], base[0] + step, rtol=1e-6)
    np.testing.assert_allclose(vec.last_action[1], base[1] - 0.5 * step, rtol=1e-6)
    assert np.array_equal(vec.last_action[2], base[2])


def test_without_an_env_it_needs_cuda_and_several_envs(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(
        ValueError,
        match=r"num_envs=4 runs ManiSkill's GPU-parallel sim \(physx_cuda\), which needs CUDA",
    ):
        BatchedResidualVecEnv(ROBOT, TASK, num_envs=4)
    with pytest.raises(ValueError, match="one env is motif_rl.rl.env.ResidualEnv"):
        BatchedResidualVecEnv(ROBOT, TASK, num_envs=1)


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_train_residual_runs_sb3_on_a_batched_env(monkeypatch, tmp_path, algo):
    import motif_rl.rl.train as train
    from motif_rl.eval.policies import load_policy
    from motif_rl.rl.callbacks import read_curve

    monkeypatch.setattr(
        torch.cuda, "is_available", lambda: True
    )  # the config accepts num_envs=4; the env is the fake
    lengths = [10, 13, 16, 19]
    monkeypatch.setattr(
        train,
        "make_vec_env",
        lambda cfg, settings: VecMonitor(
            BatchedResidualVecEnv(
                cfg.robot,
                cfg.task,
                "hold",
                env=FakeBatchedPairEnv(lengths),
                alpha=cfg.alpha_vector(A),
            )
        ),
    )
    cfg = ResidualConfig(
        policy="hold",
        robot=ROBOT,
        task=TASK,
        algo=algo,
        num_envs=4,
        steps=80,
        eval_episodes=0,
        progress_bar=False,
        checkpoint_every=40,
        progressive_steps=0,
        sac=SACSection(learning_starts=16, batch_size=16, buffer_size=200, net_arch=[16]),
        ppo=PPOSection(n_steps=10, batch_size=20, n_epochs=1, net_arch=[16]),
    )
    report = train.train_residual(cfg, tmp_path)
    assert report["env_steps"] == 80  # 20 steps of 4 rows
    rows = read_curve(tmp_path / "curve.csv")
    # row i ends an episode every lengths[i] steps; env_steps counts all 4 rows
    assert [(r["env_steps"], r["episode_length"]) for r in rows] == [
        (40, 10),
        (52, 13),
        (64, 16),
        (76, 19),
        (80, 10),
    ]
    assert all(r["episode_return"] < 0 for r in rows)
    ckpt = tmp_path / "checkpoints" / "step_00000080"
    assert (ckpt / "model.safetensors").is_file() and (
        tmp_path / "checkpoints" / "step_00000040"
    ).is_dir()
    # the refined policy acts in a batched env, within its alpha bounds
    actor = load_policy(str(ckpt), ROBOT, None)
    with torch.no_grad():
        td = TransformedEnv(FakeBatchedPairEnv([5, 5]), InitTracker()).rollout(5, actor)
    limit = actor.action_map.alpha * (actor.action_map.high - actor.action_map.low) / 2
    assert td[keys.ACTION].shape == (2, 5, A) and bool(
        ((td[keys.ACTION] - td[keys.BASE_ACTION]).abs() <= limit + 1e-6).all()
    )
