"""The policy's own task-state encoder (policy.model.context = state | both): trained by the flow
loss, normalised from the training split, saved and loaded with the policy, used by the actor."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.checkpoint import load_checkpoint
from motif_rl.config import ConfigError, load_recipe
from motif_rl.policy.actor import load_actor
from motif_rl.train.policy import train_policy

from .conftest import flow_sampler, tiny_conditioning
from .test_actor import obs
from .test_train import TINY


def _train(tmp_path, sources, context, *extra):
    cfg = load_recipe(
        "cpu", [*TINY, "policy.train.max_steps=3", f"policy.model.context={context}", *extra]
    )
    return train_policy(
        cfg, cfg.policy, tiny_conditioning(), tmp_path, sources=sources, progress=False
    )


@pytest.mark.parametrize("context", ["state", "both"])
def test_own_encoder_is_trained_saved_and_used_by_the_actor(tmp_path, synthetic_sources, context):
    final = _train(tmp_path, synthetic_sources, context, "policy.model.state_hidden=8")
    ck = load_checkpoint(final)
    assert ck.manifest["shapes"]["task_entities"] == 3
    own = {k: v for k, v in ck.model_state.items() if k.startswith("policy.observation.")}
    assert "policy.observation.position_std" in own and len(own) > 3
    # normalised from the data, not left at the identity
    assert not torch.equal(own["policy.observation.position_std"], torch.ones(3))
    # the flow loss trained it: its MLP moved away from the initialisation
    first = load_checkpoint(
        _train(
            tmp_path / "b",
            synthetic_sources,
            context,
            "policy.train.max_steps=1",
            "policy.model.state_hidden=8",
        )
    )
    w = "policy.observation.encoder.mlp.0.weight"
    assert not torch.equal(ck.model_state[w], first.model_state[w])

    actor = load_actor(final, "panda", conditioning=tiny_conditioning())
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = actor(obs())
        moved = obs()
        moved[keys.TASK_STATE] = moved[keys.TASK_STATE] + 0.5  # the objects are elsewhere
        other = load_actor(final, "panda", conditioning=tiny_conditioning())(moved)
    policy = flow_sampler(actor).policy
    ctx, mask = torch.zeros(2, 5, policy.shapes.context_dim), torch.ones(2, 5, dtype=torch.bool)
    o = obs()
    tokens, tmask = policy.policy_context(
        ctx, mask, o[keys.TASK_STATE], o[keys.TASK_STATE_MASK], o[keys.TCP_POSE]
    )
    n_own = 3 + 1  # entities + TCP
    assert tokens.shape[1] == tmask.shape[1] == n_own + (5 if context == "both" else 0)
    assert tmask[:, -2].eq(False).all()  # the masked third entity stays masked
    # the chunk depends on the task state through the policy's own tokens
    assert not torch.allclose(td[keys.POLICY_ACTION_CHUNK], other[keys.POLICY_ACTION_CHUNK])


def test_default_stage2_context_has_no_own_encoder(tmp_path, synthetic_sources):
    ck = load_checkpoint(_train(tmp_path, synthetic_sources, "stage2"))
    assert ck.manifest["shapes"]["task_entities"] == 0
    assert not any(k.startswith("policy.observation.") for k in ck.model_state)


def test_bad_context_mode_is_named():
    with pytest.raises(ConfigError, match="policy.model.context must be one of"):
        load_recipe("cpu", ["policy.model.context=pixels"])


def test_rot6d_state_rotation_trains_saves_and_deploys(tmp_path, synthetic_sources):
    final = _train(
        tmp_path,
        synthetic_sources,
        "state",
        "policy.model.state_rotation=rot6d",
        "policy.model.state_hidden=8",
    )
    ck = load_checkpoint(final)
    assert ck.config["policy"]["model"]["state_rotation"] == "rot6d"
    assert ck.model_state["policy.observation.encoder.mlp.0.weight"].shape[1] == 9  # 3 + 6
    actor = load_actor(final, "panda", conditioning=tiny_conditioning())
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        chunk = actor(obs())[keys.POLICY_ACTION_CHUNK]
    assert torch.isfinite(chunk).all()
    with pytest.raises(ConfigError, match="policy.model.state_rotation must be one of"):
        load_recipe("cpu", ["policy.model.state_rotation=euler"])
