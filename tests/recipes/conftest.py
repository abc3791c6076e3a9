"""Session-wide set-up for the recipe smoke tests.

One folder for the whole session holds: real expert demos of two pairs (generated once), a
synthetic RGB dataset (for the vision recipe), tiny random DINOv2/T5 weights, the data caches
and ONE runs root - so recipes that share stages (no-motif, gt-motif, ... vs sim-interleaved-cpu)
reuse each other's Stage I/II exactly as real runs do, and the suite stays fast.
"""

import os

import pytest
import torch

# Two PushCube pairs (150-step episodes, the shortest tasks): one Few (K=1), one Full (2 demos).
PAIRS = {"panda": "PushCube", "xarm6": "PushCube"}
ALLOCATION = "{panda: {PushCube: few}, xarm6: {PushCube: full}}"
DEMOS_PER_PAIR = 3  # full_demos (2) + demo_extra (1): validation takes the one after the kept ones

TINY_STAGES = [
    "tokenizer.model.d_model=16",
    "tokenizer.model.latent_dim=8",
    "tokenizer.model.encoder_layers=1",
    "tokenizer.model.decoder_layers=1",
    "tokenizer.model.num_heads=2",
    "tokenizer.model.codebook_size=16",
    "tokenizer.model.discriminator_hidden=16",
    "tokenizer.train.max_steps=2",
    "tokenizer.train.batch_size=8",
    "predictor.model.dim=16",
    "predictor.model.depth=1",
    "predictor.model.heads=2",
    "predictor.model.dim_head=8",
    "predictor.encoders.context_dim=16",
    "predictor.encoders.state_hidden=16",
    "predictor.encoders.fixed_dim=8",
    "predictor.train.max_steps=2",
    "predictor.train.batch_size=8",
    "predictor.eval_windows=16",
    "policy.model.hidden_size=16",
    "policy.model.num_layers=1",
    "policy.model.num_heads=2",
    "policy.model.projector_hidden=16",
    "policy.model.time_frequency_dim=16",
    "policy.train.max_steps=2",
    "policy.train.batch_size=8",
]
TINY_DP = [
    "baseline_dp.hidden_size=16",
    "baseline_dp.num_layers=1",
    "baseline_dp.num_heads=2",
    "baseline_dp.ddim_steps=2",
    "baseline_dp.train.max_steps=2",
    "baseline_dp.train.batch_size=8",
    # the U-Net (the default arch): two narrow levels, DDIM at inference
    "baseline_dp.unet.down_dims=[16, 32]",
    "baseline_dp.unet.diffusion_step_embed_dim=16",
    "baseline_dp.sampler=ddim",
]
TINY_RUN = [
    "run.demo_extra=1",
    "run.demo_workers=1",
    "run.eval_episodes=1",
    "run.eval_video=0",
    "run.eval_workers=1",
    "run.eval_pairs=panda:PushCube",
]


def tiny_data(dataset_dir) -> list[str]:
    return [
        "data.source=demos",
        f"data.dataset_dir={dataset_dir}",
        f"data.allocation={ALLOCATION}",
        "data.shots=1",
        "data.full_demos=2",
        "data.val_fraction=0.5",
    ]


@pytest.fixture(scope="session")
def session_root(tmp_path_factory):
    """The session folder; data caches and MOTIF_HOME point inside it."""
    root = tmp_path_factory.mktemp("recipes")
    saved = {k: os.environ.get(k) for k in ("MOTIF_DATA_CACHE", "MOTIF_HOME")}
    os.environ["MOTIF_DATA_CACHE"], os.environ["MOTIF_HOME"] = (
        str(root / "cache"),
        str(root / "home"),
    )
    torch.set_num_threads(1)
    yield root
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="session")
def runs_root(session_root):
    """The one runs root of the session (``<runs>/_stages`` is shared by every smoke run)."""
    return session_root / "runs"


@pytest.fixture(scope="session")
def demo_dir(session_root):
    """Real motion-planning demos of the two pairs, generated once (the pipeline's demos step
    then finds them)."""
    from motif_rl.demos.generate import GenerateConfig, generate

    out = session_root / "demos"
    failed = generate(
        GenerateConfig(
            out=out, robots=list(PAIRS), tasks=["PushCube"], num=DEMOS_PER_PAIR, workers=1
        )
    )
    assert not failed, failed
    return out


@pytest.fixture(scope="session")
def rgb_dir(session_root):
    """A synthetic dataset with 16x16 base-camera images (the vision recipe's Stages II/III read
    them)."""
    from motif_rl.data.synthetic import write_synthetic_dataset

    return write_synthetic_dataset(
        session_root / "syn_rgb",
        robots=list(PAIRS),
        tasks=["PushCube"],
        episodes_per_pair=DEMOS_PER_PAIR,
        min_steps=36,
        max_steps=48,
        seed=0,
        rgb=True,
    )


@pytest.fixture(scope="session")
def tiny_encoder_dirs(session_root):
    """Tiny random DINOv2 and T5 in the save_pretrained layout (as tests/encoders builds them; no
    download)."""
    from transformers import ByT5Tokenizer, Dinov2Config, Dinov2Model, T5Config, T5EncoderModel

    torch.manual_seed(0)
    dino = session_root / "dinov2-tiny"
    Dinov2Model(
        Dinov2Config(
            hidden_size=16,
            num_hidden_layers=1,
            num_attention_heads=2,
            intermediate_size=32,
            image_size=28,
            patch_size=14,
        )
    ).save_pretrained(dino)
    t5 = session_root / "t5-tiny"
    T5EncoderModel(
        T5Config(
            vocab_size=384,
            d_model=16,
            d_kv=8,
            d_ff=32,
            num_layers=1,
            num_heads=2,
            decoder_start_token_id=0,
        )
    ).save_pretrained(t5)
    ByT5Tokenizer().save_pretrained(t5)
    return dino, t5


@pytest.fixture(scope="session")
def smoke_overrides(demo_dir, rgb_dir, tiny_encoder_dirs):
    """recipe name -> the tiny overrides of its smoke run (a recipe missing here fails its smoke
    test)."""
    dino, t5 = tiny_encoder_dirs
    state = tiny_data(demo_dir) + TINY_STAGES + TINY_RUN
    vision = (
        tiny_data(rgb_dir)
        + TINY_STAGES
        + TINY_RUN
        + [
            "run.generate_demos=false",  # synthetic images: nothing to generate or render
            f"predictor.encoders.vision_weights={dino}",
            f"predictor.encoders.language_weights={t5}",
            "predictor.encoders.cameras=[rgb_base]",
            "predictor.encoders.image_size=28",
        ]
    )
    # the quickstart's vision variant: the trainable CNN + MiniLM on the synthetic images
    cnn = (
        tiny_data(rgb_dir)
        + TINY_STAGES
        + TINY_RUN
        + [
            "run.generate_demos=false",
            "predictor.encoders.cameras=[rgb_base]",
            "predictor.encoders.image_size=16",
            "predictor.encoders.cnn_channels=8",
        ]
    )
    return {
        "quickstart": state,
        "quickstart-rgb": cnn,
        "sim-interleaved-cpu": state,
        "sim-interleaved-paper": vision,
        "no-motif": state,
        "gt-motif": state,
        "no-ktc": state,
        "no-nce": state,
        "no-adv": state,
        "diffusion-policy": state + TINY_DP,
    }
