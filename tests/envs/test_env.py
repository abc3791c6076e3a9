"""The TorchRL env of every pair (needs the simulator: SAPIEN + a Vulkan device)."""

import functools

import pytest
import torch
from torchrl.envs import ParallelEnv
from torchrl.envs.utils import check_env_specs

from motif_rl import keys
from motif_rl.embodiment import get_embodiment
from motif_rl.envs import all_pairs, make_env
from motif_rl.envs.spec import MAX_TASK_ENTITIES

pytestmark = pytest.mark.sim


@pytest.mark.parametrize(("robot", "task"), all_pairs())
def test_pair_loads_resets_and_steps(robot, task):
    env = make_env(robot, task, seed=0)
    try:
        spec = get_embodiment(robot)
        td = env.reset()
        assert td[keys.PROPRIO].shape == (1, spec.proprio_dim)
        assert td[keys.TASK_STATE].shape == (1, MAX_TASK_ENTITIES, 7)
        assert env.action_spec.shape == (1, spec.action_dim)
        rollout = env.rollout(5, break_when_any_done=False)
        assert rollout["next", keys.SUCCESS].shape == (1, 5, 1)
        assert rollout["next", keys.SUCCESS_ONCE].dtype == torch.bool
        # TCP pose in the base frame: a unit quaternion; at rest the TCP is in front of the robot.
        torch.testing.assert_close(
            rollout["next", keys.TCP_POSE][0, :, 3:].norm(dim=-1), torch.ones(5)
        )
        assert 0.05 < td[keys.TCP_POSE][0, 0] < 0.9
        # Task entities lie in this robot's workspace (the layout moved them within reach).
        n = len(env.pair_spec.entities)
        obj = td[keys.TASK_STATE][0, 0, :3]
        assert all(
            lo - 0.1 <= v <= hi + 0.1
            for v, lo, hi in zip(obj.tolist(), spec.workspace_low, spec.workspace_high)
        )
        assert td[keys.TASK_STATE_MASK][0].tolist() == [True] * n + [False] * (
            MAX_TASK_ENTITIES - n
        )
    finally:
        env.close()


@pytest.mark.parametrize(("robot", "task"), [("panda", "PushCube"), ("widowxai", "PickCube")])
def test_check_env_specs(robot, task):
    env = make_env(robot, task, seed=0)
    check_env_specs(env)
    env.close()


def test_same_seed_same_episode_and_seed_is_reported():
    env = make_env("xarm6", "StackCube")
    env.set_seed(123)
    first = env.reset()
    env.set_seed(123)
    again = env.reset()
    torch.testing.assert_close(first[keys.TASK_STATE], again[keys.TASK_STATE])
    assert int(first[keys.EPISODE_SEED]) == 123
    other = env.reset()  # unseeded resets continue ManiSkill's seeded RNG: a new layout
    assert not torch.allclose(other[keys.TASK_STATE], first[keys.TASK_STATE])
    env.close()


def test_same_upstream_layout_across_robots_shifted_for_widowxai():
    """One seed gives every robot the same task layout, moved by the robot's layout spec."""
    world = {}
    for robot in ("panda", "widowxai"):
        env = make_env(robot, "LiftPegUpright", seed=7)
        td = env.reset()
        world[robot] = td[keys.TASK_STATE][0, 0, :2] + torch.tensor(
            get_embodiment(robot).base_position[:2]
        )
        env.close()
    center = torch.tensor([-0.25, 0.0])  # envs/robots/widowxai.yaml
    torch.testing.assert_close(world["widowxai"], world["panda"] + center, atol=1e-4, rtol=0)


def test_success_once_latches_and_resets_with_episode():
    env = make_env("panda", "PushCube", seed=0)
    td = env.reset()
    env._success_once[:] = True  # as if solved earlier in the episode
    td = env.rand_step(td)
    assert bool(td["next", keys.SUCCESS_ONCE])
    td = env.reset()
    assert not bool(td[keys.SUCCESS_ONCE])
    env.close()


def test_ignore_terminations_keeps_terminated_false():
    env = make_env("panda", "PushCube", seed=0, ignore_terminations=True)
    td = env.reset()
    env.maniskill_env.evaluate = lambda: {
        "success": torch.ones(1, dtype=torch.bool),
        "fail": torch.zeros(1, dtype=torch.bool),
    }
    td = env.rand_step(td)
    assert bool(td["next", keys.SUCCESS]) and not bool(td["next", keys.TERMINATED])
    env.close()


def test_partial_reset_mask():
    env = make_env("panda", "PullCube", seed=0)
    env.reset()
    td = env.reset(env.reset().set("_reset", torch.ones(1, 1, dtype=torch.bool)))
    assert td[keys.PROPRIO].shape == (1, 18)
    env.close()


def test_runs_in_a_collector():
    from torchrl.collectors import Collector

    collector = Collector(
        functools.partial(make_env, "widowxai", "PushCube", seed=0),
        policy=None,
        frames_per_batch=20,
        total_frames=40,
    )
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2 and batches[0]["next", keys.SUCCESS_ONCE].shape == (1, 20, 1)


def test_runs_in_parallel_env():
    env = ParallelEnv(2, functools.partial(make_env, "panda", "PickCube", seed=0))
    try:
        rollout = env.rollout(3)
        assert rollout[keys.TCP_POSE].shape == (2, 1, 3, 7)
    finally:
        env.close()


def test_bad_input_errors():
    with pytest.raises(KeyError, match="registered robots"):
        make_env("ur5", "PushCube")
    with pytest.raises(KeyError, match="available tasks"):
        make_env("panda", "PushCubes")
    with pytest.raises(ValueError, match="obs mode"):
        make_env("panda", "PushCube", obs="depth")
    with pytest.raises(ValueError, match="num_envs"):
        make_env("panda", "PushCube", num_envs=0)


def test_missing_assets_error_before_simulation(tmp_path, monkeypatch):
    monkeypatch.setenv("MS_ASSET_DIR", str(tmp_path))
    with pytest.raises(Exception, match="motif-rl assets"):
        make_env("widowxai", "PushCube")


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA (ManiSkill GPU sim)")
def test_gpu_parallel_sim():
    env = make_env("panda", "PushCube", num_envs=4, seed=0)
    rollout = env.rollout(3)
    assert rollout[keys.PROPRIO].shape == (4, 3, 18)
    env.close()


def test_episode_seed_schedule_is_consumed_one_per_reset():
    env = make_env("panda", "PushCube", episode_seeds=[1_000_003, 1_000_004])
    assert [int(env.reset()[keys.EPISODE_SEED]) for _ in range(2)] == [1_000_003, 1_000_004]
    env.reset()  # schedule exhausted: ManiSkill's RNG takes over
    env.close()
