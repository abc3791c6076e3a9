"""The policy's own image encoder (policy.model.context with "images"): a CNN over the cameras
trained by the flow loss, started from the Stage II CNN or from scratch, saved with the policy and
used by the actor on RGB observations, with clear errors for what cannot work."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.checkpoint import load_checkpoint
from motif_rl.config import ConfigError, load_recipe
from motif_rl.eval.policies import trained_observation
from motif_rl.policy.actor import load_actor
from motif_rl.policy.flow import FlowMatching
from motif_rl.policy.loss import FlowPolicyLoss
from motif_rl.policy.model import MotifFlowPolicy
from motif_rl.policy.vision import ImageTokens
from motif_rl.train.policy import train_policy

from .conftest import (
    D_C,
    make_synthetic_sources,
    shapes,
    stage3_batch,
    tiny_conditioning,
    tiny_model_config,
)
from .test_actor import obs
from .test_train import TINY

CAMS = [keys.RGB_BASE]
IMG = 16  # the synthetic dataset's image side
OWN = [
    "policy.model.image_cameras=[rgb_base]",
    f"policy.model.image_size={IMG}",
    "policy.model.image_channels=4",
]


def images(B=2, seed=0, size=IMG) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (B, size, size, 3), generator=g, dtype=torch.uint8)


@pytest.fixture(scope="module")
def rgb_sources(tmp_path_factory):
    """Stage III windows of a tiny synthetic dataset with base-camera images."""
    sources = make_synthetic_sources(tmp_path_factory.mktemp("policy-rgb"), rgb=True)
    assert keys.RGB_BASE in sources[0].sample(2, torch.Generator().manual_seed(0)).keys()
    return sources


def _train(tmp_path, sources, context, *extra, conditioning=None):
    cfg = load_recipe("cpu", [*TINY, f"policy.model.context={context}", *OWN, *extra])
    return train_policy(
        cfg,
        cfg.policy,
        conditioning or tiny_conditioning(cnn_cameras=CAMS),
        tmp_path,
        sources=sources,
        progress=False,
    )


def test_image_tokens_shapes_and_stage2_copy():
    cond = tiny_conditioning(cnn_cameras=CAMS)
    own = ImageTokens(D_C, CAMS, IMG, 4)
    x = images(3)
    tokens, mask = own(x)
    assert tokens.shape == (3, (IMG // 8) ** 2, D_C) and mask.shape == (3, 4) and mask.all()
    stage2 = cond.context.parts["vision"]
    expected = cond.context.proj["vision"](stage2(x)[0])
    assert not torch.allclose(tokens, expected)  # random start differs
    own.copy_from_stage2(cond.context)
    assert torch.allclose(own(x)[0], expected)  # the copy = Stage II's CNN + its projection
    # a copy, not a shared module: training the policy's CNN leaves Stage II's as it was
    own.encoder.image_encoder.net[0].weight.data.add_(1.0)
    assert not torch.equal(
        own.encoder.image_encoder.net[0].weight, stage2.image_encoder.net[0].weight
    )
    with pytest.raises(ValueError, match="reads 1 cameras"):
        own(x, x)


def test_stage2_copy_names_the_fix_when_the_stage2_encoder_differs():
    with pytest.raises(ValueError, match="no vision encoder.*image_init=scratch"):
        ImageTokens(D_C, CAMS, IMG, 4).copy_from_stage2(tiny_conditioning().context)
    with pytest.raises(ValueError, match="reads \\['rgb_base'\\].*image_cameras"):
        ImageTokens(D_C, [keys.RGB_WRIST], IMG, 4).copy_from_stage2(
            tiny_conditioning(cnn_cameras=CAMS).context
        )
    with pytest.raises(ValueError, match="other shapes.*image_size"):
        ImageTokens(D_C, CAMS, 2 * IMG, 4).copy_from_stage2(
            tiny_conditioning(cnn_cameras=CAMS).context
        )


@pytest.mark.parametrize("context", ["images", "stage2+images", "stage2+state+images"])
def test_policy_context_parts_and_the_flow_loss_trains_the_cnn(context):
    cfg = tiny_model_config(
        context=context, image_cameras=CAMS, image_size=IMG, image_channels=4, state_hidden=8
    )
    s = shapes()
    s.task_entities = 3
    policy = MotifFlowPolicy(cfg, s)
    B = 6
    batch = stage3_batch(B)
    o = obs(B=B)
    for k in (keys.TASK_STATE, keys.TASK_STATE_MASK, keys.TCP_POSE):
        batch[k] = o[k]
    batch[keys.RGB_BASE] = images(B)
    tokens, mask = policy.policy_context(
        batch[keys.CONTEXT_TOKENS],
        batch[keys.CONTEXT_MASK],
        batch[keys.TASK_STATE],
        batch[keys.TASK_STATE_MASK],
        batch[keys.TCP_POSE],
        batch[keys.RGB_BASE],
    )
    n = {"stage2": 5, "state": 3 + 1, "images": (IMG // 8) ** 2}
    assert tokens.shape == (B, sum(n[p] for p in context.split("+")), D_C)
    assert mask.shape == tokens.shape[:2] and mask.dtype == torch.bool
    if context.startswith("stage2"):
        assert torch.equal(mask[:, :5], batch[keys.CONTEXT_MASK])  # the Stage II mask is kept
    # the DiT's gates start at zero (adaLN-zero): one step opens them, then the flow loss's
    # gradient reaches the CNN through the cross-attention
    loss_module = FlowPolicyLoss(policy, FlowMatching())
    opt = torch.optim.Adam(policy.parameters(), lr=1e-2)
    for _ in range(2):
        opt.zero_grad()
        loss_module(batch)["loss_flow"].backward()
        opt.step()
    grad = policy.images.encoder.image_encoder.net[0].weight.grad
    assert grad is not None and grad.abs().sum() > 0
    del batch[keys.RGB_BASE]
    with pytest.raises(KeyError, match="reads 'rgb_base'.*demos render"):
        FlowPolicyLoss(policy, FlowMatching())(batch)


def test_trained_from_the_stage2_cnn_saved_and_used_by_the_actor(tmp_path, rgb_sources):
    cond = tiny_conditioning(cnn_cameras=CAMS)
    final = _train(tmp_path, rgb_sources, "images", "policy.train.max_steps=3", conditioning=cond)
    ck = load_checkpoint(final)
    own = {k: v for k, v in ck.model_state.items() if k.startswith("policy.images.")}
    assert own and not any(k.startswith("policy.observation.") for k in ck.model_state)
    assert ck.manifest["shapes"]["task_entities"] == 0  # no task-state encoder: pixels only
    # started from Stage II's CNN and moved from it with training
    w = "policy.images.encoder.image_encoder.net.0.weight"
    start = cond.context.parts["vision"].image_encoder.net[0].weight
    assert own[w].shape == start.shape and not torch.equal(own[w], start)
    one = load_checkpoint(
        _train(
            tmp_path / "one", rgb_sources, "images", "policy.train.max_steps=1", conditioning=cond
        )
    )
    assert (one.model_state[w] - start).abs().max() < (own[w] - start).abs().max()

    actor = load_actor(final, "panda", conditioning=cond)
    o = obs()
    o[keys.RGB_BASE] = images(2, seed=1)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a = actor(o.clone())[keys.ACTION]
        o2 = o.clone()
        o2[keys.RGB_BASE] = images(2, seed=2)
        o2[keys.TASK_STATE] = torch.full_like(o2[keys.TASK_STATE], float("nan"))
        b = load_actor(final, "panda", conditioning=cond)(o2)[keys.ACTION]
    assert torch.isfinite(b).all()  # reads no object poses
    assert not torch.allclose(a, b)  # the image changes the action
    assert trained_observation(str(final))[0] == "rgb"


def test_scratch_init_and_config_errors(tmp_path, rgb_sources):
    # a Stage II without a CNN: image_init=stage2 says what to do; scratch trains
    with pytest.raises(ValueError, match="image_init=scratch"):
        _train(
            tmp_path / "a",
            rgb_sources,
            "images",
            "policy.train.max_steps=1",
            conditioning=tiny_conditioning(),
        )
    final = _train(
        tmp_path / "b",
        rgb_sources,
        "stage2+images",
        "policy.train.max_steps=1",
        "policy.model.image_init=scratch",
        conditioning=tiny_conditioning(),
    )
    assert any(k.startswith("policy.images.") for k in load_checkpoint(final).model_state)
    with pytest.raises(ConfigError, match="policy.model.context must be one of"):
        load_recipe("cpu", ["policy.model.context=images+stage2"])
    with pytest.raises(ConfigError, match="image_cameras must be distinct camera keys"):
        load_recipe("cpu", ["policy.model.context=images", "policy.model.image_cameras=[rgb_top]"])
    with pytest.raises(ConfigError, match="image_size must be a positive multiple of 8"):
        load_recipe("cpu", ["policy.model.context=images", "policy.model.image_size=60"])
    with pytest.raises(ConfigError, match="image_init must be one of"):
        load_recipe("cpu", ["policy.model.image_init=dino"])


def test_images_in_the_context_need_images_in_the_dataset(tmp_path, synthetic_sources):
    src, _ = synthetic_sources  # a dataset without cameras
    with pytest.raises(KeyError, match="demos render"):
        _train(tmp_path, (src, src), "images", "policy.train.max_steps=1")


def test_random_shift_moves_images_in_training_only():
    from motif_rl.policy.vision import random_shift

    torch.manual_seed(0)
    x = images(8, size=32)
    shifted = random_shift(x, 2, IMG)  # 2 px at 16 = 4 px at 32
    assert shifted.shape == x.shape and shifted.dtype == torch.uint8
    moved = [not torch.equal(a, b) for a, b in zip(shifted, x)]
    assert any(moved)
    # each image is the original moved by at most 4 px: some offset reproduces its centre
    for a, b in zip(shifted, x):
        assert any(
            torch.equal(a[8:24, 8:24], b[8 + dy : 24 + dy, 8 + dx : 24 + dx])
            for dy in range(-4, 5)
            for dx in range(-4, 5)
        )
    own = ImageTokens(D_C, CAMS, IMG, 4, shift=2)
    batch = images(4)
    own.train()
    assert not torch.allclose(own(batch)[0], own(batch)[0])  # a fresh shift per call
    own.eval()
    assert torch.equal(own(batch)[0], own(batch)[0])  # rollouts: as rendered
    plain = ImageTokens(D_C, CAMS, IMG, 4).eval()
    plain.load_state_dict(own.state_dict())
    assert torch.equal(own(batch)[0], plain(batch)[0])  # the shift adds no weights
    cfg = tiny_model_config(
        context="images", image_cameras=CAMS, image_size=IMG, image_channels=4, image_shift=2
    )
    assert MotifFlowPolicy(cfg, shapes()).images.shift == 2  # the config reaches the encoder
    with pytest.raises(ConfigError, match="image_shift must be in"):
        load_recipe("cpu", ["policy.model.context=images", "policy.model.image_shift=40"])
