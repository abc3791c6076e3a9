"""A refined (residual) policy evaluated by ``motif-rl eval``: its base re-loads with the
test-time settings the residual was trained with (its manifest's ``base_test_time``)."""

import torch
from torchrl.envs import InitTracker, TransformedEnv

from motif_rl.eval.policies import hold_policy, load_policy
from motif_rl.residual.actor import save_residual
from motif_rl.residual.base import BaseActor
from motif_rl.residual.network import ResidualMLP, ResidualNetConfig
from motif_rl.rl.mdp import make_residual_action, observation_layout
from tests.rl.fake_batched_env import FakeBatchedPairEnv

ROBOT = "widowxai"


def test_the_refined_policy_reloads_its_base_with_the_recorded_settings(monkeypatch, tmp_path):
    from motif_rl.eval import policies

    env = TransformedEnv(FakeBatchedPairEnv([5]), InitTracker())
    layout = observation_layout(env.base_env, BaseActor(hold_policy(ROBOT)))
    settings = {"policy.actor.n_action_steps": 12}
    ckpt = save_residual(
        tmp_path / "ckpt",
        residual=ResidualMLP(ResidualNetConfig(obs_dim=layout.dim, action_dim=layout.action_dim)),
        action_map=make_residual_action(env, 0.2),
        layout=layout,
        config={},
        manifest={
            "robot": ROBOT,
            "task": "PushCube",
            "base_policy": "hold",
            "algo": "sac",
            "step": 0,
            "base_test_time": settings,
        },
    )
    real, asked = policies.load_policy, []

    def spy(spec, robot, env, test_time=None):
        if spec == "hold":  # the base: record its settings, act as hold
            asked.append(dict(test_time or {}))
            return hold_policy(robot)
        return real(spec, robot, env, test_time)

    monkeypatch.setattr(policies, "load_policy", spy)
    actor = load_policy(str(ckpt), ROBOT, None)
    assert asked == [settings] and actor.base is not None
    with torch.no_grad():
        env.rollout(3, actor)
