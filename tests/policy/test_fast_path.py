"""The deployment fast path: ``MotifFlowPolicy.sample_fast`` and ``DiT.infer`` against the plain
``sample`` / ``forward``, inside and outside the deployed actor."""

import pickle
from copy import deepcopy

import pytest
import torch
import torch.nn.functional as F
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.nn.dit import DiT, gelu_tanh_
from motif_rl.policy.flow import FlowMatching
from motif_rl.policy.model import MotifFlowPolicy

from .conftest import H_A, shapes, stage3_batch, tiny_model_config

TOL = dict(
    atol=2e-5, rtol=1e-4
)  # float rounding (fused adaLN, batched time conditioning), not a different function


def _policy(motifs=True, seed=0, **cfg) -> MotifFlowPolicy:
    """A tiny policy with every parameter perturbed: adaLN-Zero starts as the identity, which
    would hide errors."""
    torch.manual_seed(seed)
    policy = MotifFlowPolicy(tiny_model_config(**cfg), shapes(motifs=motifs))
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(torch.randn_like(p) * 0.2)
    return policy.eval()


def _inputs(b, motifs=True):
    return (
        b[keys.PROPRIO],
        b[keys.ROBOT_ID],
        b[keys.MOTIF_Z_Q] if motifs else None,
        b[keys.CONTEXT_TOKENS],
        b[keys.CONTEXT_MASK],
    )


def _both(policy, flow, args, seed=1):
    noise = torch.randn(
        args[0].shape[0],
        H_A,
        policy.shapes.action_dim_max,
        generator=torch.Generator().manual_seed(seed),
    )
    return policy.sample(flow, *args, noise=noise), policy.sample_fast(flow, *args, noise=noise)


@pytest.mark.parametrize("motifs", [True, False])
@pytest.mark.parametrize(
    "flow",
    [FlowMatching(steps=4), FlowMatching(steps=3), FlowMatching(steps=2, integrator="rk4")],
    ids=["euler4", "euler3", "rk4x2"],
)
def test_sample_fast_equals_sample_on_random_inputs(motifs, flow):
    policy = _policy(motifs)
    for seed, robot_ids, n in (
        (0, [0, 1, 2, 0], 4),
        (1, [1, 1], 1),
        (2, [2, 2, 2], 3),
    ):  # mixed batch, batch 1, one-robot batch
        b = stage3_batch(seed=seed, robot_ids=robot_ids)[:n]
        ref, fast = _both(policy, flow, _inputs(b, motifs))
        assert ref.abs().max() > 0.1  # a non-trivial chunk
        torch.testing.assert_close(fast, ref, **TOL)
        assert fast.shape == (n, H_A, policy.shapes.action_dim_max)


@pytest.mark.parametrize("layers", [1, 3])
def test_sample_fast_masks_context_like_sample(layers):
    policy = _policy(num_layers=layers)
    b = stage3_batch(B=4, robot_ids=[0, 1, 2, 0])
    mask = b[keys.CONTEXT_MASK]
    mask[1, 3:] = False  # some padding
    mask[2] = False  # no real context token at all
    ref, fast = _both(policy, FlowMatching(), _inputs(b))
    torch.testing.assert_close(fast, ref, **TOL)
    # and the masked tokens really are ignored by both
    b2 = b.clone()
    b2[keys.CONTEXT_TOKENS][1, 3:] = 50.0
    b2[keys.CONTEXT_TOKENS][2] = -50.0
    torch.testing.assert_close(_both(policy, FlowMatching(), _inputs(b2))[1], fast, **TOL)


def test_time_conditioning_cache_follows_the_weights():
    policy = _policy()
    flow = FlowMatching()
    args = _inputs(stage3_batch(B=2, robot_ids=[0, 1]))
    before = _both(policy, flow, args)[1]
    with torch.no_grad():  # in place, as an optimiser or load_state_dict does
        policy.dit.blocks[0].ada[1].weight.mul_(-1.0)
        policy.time_embedding.mlp[0].bias.add_(0.5)
    ref, fast = _both(policy, flow, args)
    torch.testing.assert_close(fast, ref, **TOL)
    assert not torch.allclose(fast, before, atol=1e-3)  # the cached conditioning was not reused
    other = _policy(seed=3)
    policy.load_state_dict(other.state_dict())
    ref, fast = _both(policy, flow, args)
    torch.testing.assert_close(fast, ref, **TOL)
    torch.testing.assert_close(fast, _both(other, flow, args)[1], **TOL)


def test_fast_path_adds_no_state_and_train_mode_is_sample():
    policy = _policy(dropout=0.3)
    flow = FlowMatching()
    keys_before = {k: v.shape for k, v in policy.state_dict().items()}
    args = _inputs(stage3_batch(B=2, robot_ids=[0, 0]))
    first = policy.sample_fast(flow, *args, noise=torch.ones(2, H_A, policy.shapes.action_dim_max))
    assert not torch.is_inference(first)  # an ordinary tensor: callers may modify it in place
    assert {k: v.shape for k, v in policy.state_dict().items()} == keys_before
    for copy in (
        deepcopy(policy),
        pickle.loads(pickle.dumps(policy)),
    ):  # what collectors do with a policy
        torch.testing.assert_close(
            copy.sample_fast(flow, *args, noise=torch.ones(2, H_A, policy.shapes.action_dim_max)),
            first,
            rtol=0,
            atol=0,
        )
    policy.train()  # dropout active: the fast path (eval semantics) steps aside
    torch.manual_seed(5)
    a = policy.sample_fast(flow, *args)
    torch.manual_seed(5)
    torch.testing.assert_close(a, policy.sample(flow, *args), rtol=0, atol=0)


def test_dit_infer_equals_forward_on_the_last_tokens():
    torch.manual_seed(0)
    dit = DiT(16, depth=3, num_heads=2).eval()
    with torch.no_grad():
        for p in dit.parameters():
            p.add_(torch.randn_like(p) * 0.2)
        x, ctx = torch.randn(3, 9, 16), torch.randn(3, 5, 16)
        mask = torch.tensor([[1, 1, 1, 0, 0], [1, 1, 1, 1, 1], [0, 0, 0, 0, 0]], dtype=torch.bool)
        cond = torch.randn(1, 16)
        ref = dit(x, cond.expand(3, -1), ctx, mask)
        step = dit.time_modulation(cond)[0]
        cache = dit.context_cache(ctx)
        masks = DiT.inference_masks(mask, x.dtype)
        torch.testing.assert_close(dit.infer(x, step, cache, *masks), ref, **TOL)
        torch.testing.assert_close(dit.infer(x, step, cache, *masks, n_out=4), ref[:, -4:], **TOL)
        assert DiT.inference_masks(torch.ones(3, 5, dtype=torch.bool), x.dtype) == (None, None)


def test_gelu_tanh_in_place():
    x = torch.linspace(-8, 8, 4001)
    torch.testing.assert_close(
        gelu_tanh_(x.clone()), F.gelu(x, approximate="tanh"), atol=1e-6, rtol=1e-5
    )


# -- the deployed actor ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def actor():
    from motif_rl.data.buffer import padded_dims
    from motif_rl.data.normalization import NormalizationStats
    from motif_rl.embodiment import list_embodiments
    from motif_rl.policy.actor import make_actor
    from motif_rl.policy.model import PolicyShapes

    from .conftest import tiny_conditioning

    cond = tiny_conditioning()
    p_max, a_max = padded_dims()
    m, d_e = cond.motif_shape
    torch.manual_seed(0)
    policy = MotifFlowPolicy(
        tiny_model_config(),
        PolicyShapes(list_embodiments(), H_A, a_max, p_max, cond.context_dim, d_e, m),
    )
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(torch.randn_like(p) * 0.2)
    R = len(list_embodiments())
    stats = NormalizationStats(
        list_embodiments(),
        -torch.ones(R, p_max),
        torch.ones(R, p_max),
        -2 * torch.ones(R, a_max),
        2 * torch.ones(R, a_max),
    )
    return make_actor(policy, FlowMatching(), cond, stats, "panda", "predicted", n_action_steps=8)


def _obs(B=2):
    from .test_actor import obs

    return obs("panda", B=B)


def test_actor_chunk_is_the_plain_sample(actor):
    """The whole deployed chain (fast path inside) gives the chunk that plain ``model.sample``
    gives."""
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = actor.actor(_obs())
    sampler = actor.actor.module[2].module
    policy, normalizer = sampler.policy, actor.actor.module[3].module.normalizer
    B = td.shape[0]
    noise = sampler.fixed_noise.expand(B, -1, -1)
    ref = policy.sample(
        sampler.flow,
        td[keys.POLICY_PROPRIO],
        td[keys.ROBOT_ID],
        td[keys.MOTIF_Z_Q],
        td[keys.CONTEXT_TOKENS],
        td[keys.CONTEXT_MASK],
        noise=noise,
        action_dim_mask=sampler.dim_mask.expand(B, -1),
    )
    torch.testing.assert_close(td[keys.ACTION_CHUNK], ref, **TOL)
    torch.testing.assert_close(
        td[keys.POLICY_ACTION_CHUNK], normalizer.denormalize(ref, td[keys.ROBOT_ID])[..., :8], **TOL
    )
    sampler.fast = (
        False  # the plain path through the actor (what the latency benchmark compares against)
    )
    try:
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            plain = actor.actor(_obs())
    finally:
        sampler.fast = True
    torch.testing.assert_close(plain[keys.ACTION_CHUNK], ref, rtol=0, atol=0)


def test_deterministic_rollouts_repeat_bit_for_bit(actor):
    runs = []
    for _ in range(2):
        td, actions = _obs(1), []
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            for step in range(12):
                td[keys.IS_INIT] = torch.tensor([[step == 0]])
                actions.append(actor(td)[keys.ACTION].clone())
        runs.append(torch.stack(actions))
    torch.testing.assert_close(runs[0], runs[1], rtol=0, atol=0)
