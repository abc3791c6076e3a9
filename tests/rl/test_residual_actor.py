"""The refined policy's checkpoint and loader (motif_rl.residual.actor), on a fake env."""

import pytest
import torch
from torchrl.envs import InitTracker, TransformedEnv

from motif_rl import keys
from motif_rl.checkpoint import CheckpointError
from motif_rl.eval.policies import hold_policy, load_policy
from motif_rl.residual.actor import ResidualActor, load_residual_actor, save_residual
from motif_rl.residual.base import BaseActor
from motif_rl.residual.network import ResidualMLP, ResidualNetConfig
from motif_rl.rl.mdp import make_residual_action, observation_layout
from tests.rl.fake_batched_env import FakeBatchedPairEnv

ROBOT, TASK = "widowxai", "PushCube"


@pytest.fixture
def residual_ckpt(tmp_path):
    """A hold-based residual checkpoint with a non-zero residual network."""
    env = TransformedEnv(FakeBatchedPairEnv([5, 5]), InitTracker())
    layout = observation_layout(env.base_env, BaseActor(hold_policy(ROBOT)))
    net = ResidualMLP(ResidualNetConfig(obs_dim=layout.dim, action_dim=layout.action_dim))
    return save_residual(
        tmp_path / "ckpt",
        residual=net.eval(),
        action_map=make_residual_action(env, 0.2),
        layout=layout,
        config={},
        manifest={"robot": ROBOT, "task": TASK, "base_policy": "hold", "algo": "sac", "step": 0},
    )


def _rollout(actor):
    env = TransformedEnv(FakeBatchedPairEnv([5, 5]), InitTracker())
    with torch.no_grad():
        return env.rollout(5, actor)


def test_the_registry_loads_the_base_policy_recorded_in_the_checkpoint(residual_ckpt):
    actor = load_policy(str(residual_ckpt), ROBOT, None)
    assert isinstance(actor, ResidualActor)
    td = _rollout(actor)
    limit = actor.action_map.alpha * (actor.action_map.high - actor.action_map.low) / 2
    delta = (td[keys.ACTION] - td[keys.BASE_ACTION]).abs()
    assert bool((delta <= limit + 1e-6).all()) and bool((delta > 0).any())


def test_the_base_comes_from_the_caller(residual_ckpt):
    asked = []

    def load_base(spec, robot, test_time):
        asked.append((spec, robot, test_time))
        return hold_policy(robot)

    by_loader = load_residual_actor(residual_ckpt, ROBOT, load_base=load_base)
    given = load_residual_actor(residual_ckpt, ROBOT, base=hold_policy(ROBOT))
    assert asked == [("hold", ROBOT, {})]  # no base settings recorded: the base's own
    assert torch.equal(_rollout(by_loader)[keys.ACTION], _rollout(given)[keys.ACTION])
    with pytest.raises(TypeError, match="needs the base actor"):
        load_residual_actor(residual_ckpt, ROBOT)


def test_a_residual_acts_only_for_its_robot(residual_ckpt):
    with pytest.raises(CheckpointError, match="trained on 'widowxai'; it cannot act for 'panda'"):
        load_policy(str(residual_ckpt), "panda", None)
