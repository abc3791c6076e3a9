"""Per-embodiment projectors, the motif switch, and the loss module."""

import pytest
import torch

from motif_rl import keys
from motif_rl.embodiment import get_embodiment, list_embodiments
from motif_rl.policy.flow import FlowMatching
from motif_rl.policy.loss import FlowPolicyLoss
from motif_rl.policy.model import MotifFlowPolicy
from motif_rl.policy.projectors import EmbodimentProjectors, UnknownRobotError

from .conftest import H_A, M, shapes, stage3_batch, tiny_model_config


@pytest.mark.parametrize("robot", ["panda", "xarm6", "widowxai"])
def test_projector_shapes_per_robot(robot):
    spec = get_embodiment(robot)
    proj = EmbodimentProjectors(
        list_embodiments(), hidden_size=16, projector_hidden=8, state_tokens=2
    )
    # each robot's own encoders read exactly its own dims
    assert proj.state_encoders[robot](torch.randn(3, spec.proprio_dim)).shape == (3, 32)
    assert proj.action_encoders[robot](torch.randn(3, H_A, spec.action_dim)).shape == (3, H_A, 16)
    assert proj.action_decoders[robot](torch.randn(3, H_A, 16)).shape == (3, H_A, spec.action_dim)
    rid = torch.full((3,), list_embodiments().index(robot))
    assert proj.encode_state(torch.randn(3, 24), rid).shape == (3, 2, 16)
    out = proj.decode_actions(torch.randn(3, H_A, 16), rid, a_max=8)
    assert out.shape == (3, H_A, 8)
    assert (out[..., spec.action_dim :] == 0).all()  # padded dims stay zero


def test_mixed_batch_routes_each_sample_through_its_robot():
    torch.manual_seed(0)
    proj = EmbodimentProjectors(list_embodiments(), hidden_size=16, projector_hidden=8)
    x = torch.randn(6, H_A, 8)
    rid = torch.tensor([0, 1, 2, 2, 1, 0])
    mixed = proj.encode_actions(x, rid)
    for i in range(6):  # the same as running each sample alone
        torch.testing.assert_close(
            mixed[i : i + 1], proj.encode_actions(x[i : i + 1], rid[i : i + 1])
        )
    # padded dims of a 7-D robot do not leak in
    x2 = x.clone()
    x2[rid == 1, :, 7] = 99.0
    torch.testing.assert_close(proj.encode_actions(x2, rid), mixed)


def test_unknown_robot_lists_known_ones():
    policy = MotifFlowPolicy(tiny_model_config(), shapes(robots=["panda", "xarm6"]))
    b = stage3_batch(B=3)  # contains widowxai (id 2)
    with pytest.raises(UnknownRobotError, match=r"widowxai.*knows panda, xarm6"):
        policy(
            b[keys.ACTION_CHUNK],
            torch.rand(3),
            b[keys.PROPRIO],
            b[keys.ROBOT_ID],
            b[keys.MOTIF_Z_Q],
            b[keys.CONTEXT_TOKENS],
        )


def test_motif_switch_changes_inputs_not_the_rest():
    torch.manual_seed(0)
    on = MotifFlowPolicy(tiny_model_config(), shapes(motifs=True))
    off = MotifFlowPolicy(tiny_model_config(), shapes(motifs=False))
    assert on.motif_encoder is not None and off.motif_encoder is None
    b = stage3_batch()
    args = (b[keys.PROPRIO], b[keys.ROBOT_ID], None, b[keys.CONTEXT_TOKENS], b[keys.CONTEXT_MASK])
    prefix_off = off.prepare(*args)[0]
    prefix_on = on.prepare(
        b[keys.PROPRIO],
        b[keys.ROBOT_ID],
        b[keys.MOTIF_Z_Q],
        b[keys.CONTEXT_TOKENS],
        b[keys.CONTEXT_MASK],
    )[0]
    assert (
        prefix_off.shape[1] == 1 and prefix_on.shape[1] == 1 + M
    )  # q_in = [state, motifs, actions]
    # same trunk/projector parameter names apart from f_k
    names_on = {n for n, _ in on.named_parameters()} - {
        "motif_encoder.weight",
        "motif_encoder.bias",
    }
    assert names_on == {n for n, _ in off.named_parameters()}
    with pytest.raises(ValueError, match="no motif tokens"):
        on.prepare(*args)
    # a motif-conditioned policy's output depends on the motifs
    with torch.no_grad():
        for blk in on.dit.blocks:
            blk.ada[1].bias.normal_(0, 0.5)
        on.dit.ada_out[1].bias.normal_(0, 0.5)
    x, tau = torch.randn(6, H_A, 8), torch.rand(6)
    v1 = on(
        x,
        tau,
        b[keys.PROPRIO],
        b[keys.ROBOT_ID],
        b[keys.MOTIF_Z_Q],
        b[keys.CONTEXT_TOKENS],
        b[keys.CONTEXT_MASK],
    )
    v2 = on(
        x,
        tau,
        b[keys.PROPRIO],
        b[keys.ROBOT_ID],
        b[keys.MOTIF_Z_Q] + 1,
        b[keys.CONTEXT_TOKENS],
        b[keys.CONTEXT_MASK],
    )
    assert not torch.allclose(v1, v2)


def test_bad_shapes_are_named():
    policy = MotifFlowPolicy(tiny_model_config(), shapes())
    b = stage3_batch(B=3)
    with pytest.raises(ValueError, match=r"motif tokens have shape .*tokenizer differs"):
        policy(
            b[keys.ACTION_CHUNK],
            torch.rand(3),
            b[keys.PROPRIO],
            b[keys.ROBOT_ID],
            torch.randn(3, M, 3),
            b[keys.CONTEXT_TOKENS],
        )
    with pytest.raises(ValueError, match=r"action chunk has shape \(3, 16, 7\)"):
        policy(
            b[keys.ACTION_CHUNK][..., :7],
            torch.rand(3),
            b[keys.PROPRIO],
            b[keys.ROBOT_ID],
            b[keys.MOTIF_Z_Q],
            b[keys.CONTEXT_TOKENS],
        )
    with pytest.raises(ValueError, match="context_tokens have width"):
        policy(
            b[keys.ACTION_CHUNK],
            torch.rand(3),
            b[keys.PROPRIO],
            b[keys.ROBOT_ID],
            b[keys.MOTIF_Z_Q],
            b[keys.CONTEXT_TOKENS][..., :4],
        )


def test_loss_is_finite_trains_and_ignores_padding():
    torch.manual_seed(0)
    policy = MotifFlowPolicy(tiny_model_config(), shapes())
    loss_module = FlowPolicyLoss(policy, FlowMatching())
    b = stage3_batch()
    out = loss_module(b)
    assert set(out.keys()) == {"loss_flow", "tau_mean"}
    assert torch.isfinite(out["loss_flow"])
    # padded chunk steps / dims change nothing (same RNG draw)
    b2 = b.clone()
    b2[keys.ACTION_CHUNK][0, 12:] = 50.0
    torch.manual_seed(1)
    l1 = loss_module(b)["loss_flow"]
    torch.manual_seed(1)
    l2 = loss_module(b2)["loss_flow"]
    torch.testing.assert_close(l1, l2)
    # a few steps of AdamW lower it on a fixed batch
    opt = torch.optim.AdamW(policy.parameters(), lr=3e-3)
    torch.manual_seed(2)
    first = None
    for _ in range(60):
        loss = loss_module(b)["loss_flow"]
        first = first if first is not None else float(loss.detach())
        opt.zero_grad()
        loss.backward()
        opt.step()
    torch.manual_seed(2)
    assert float(loss_module(b)["loss_flow"]) < first


def test_sample_gives_padded_chunk_and_fixed_noise_repeats():
    torch.manual_seed(0)
    policy = MotifFlowPolicy(tiny_model_config(), shapes()).eval()
    b = stage3_batch(B=3)
    noise = torch.randn(3, H_A, 8)
    args = (
        FlowMatching(),
        b[keys.PROPRIO],
        b[keys.ROBOT_ID],
        b[keys.MOTIF_Z_Q],
        b[keys.CONTEXT_TOKENS],
        b[keys.CONTEXT_MASK],
    )
    a = policy.sample(*args, noise=noise, action_dim_mask=b[keys.ACTION_DIM_MASK])
    assert a.shape == (3, H_A, 8)
    torch.testing.assert_close(
        a, policy.sample(*args, noise=noise, action_dim_mask=b[keys.ACTION_DIM_MASK])
    )
    assert (a[1, :, 7] == 0).all()  # xarm6 is 7-D
