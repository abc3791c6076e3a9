import pytest
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.config.policy import PolicyModelConfig
from motif_rl.data.buffer import dim_mask_tables, padded_dims
from motif_rl.embodiment import list_embodiments
from motif_rl.policy.model import PolicyShapes

H_A, M, D_E, N_C, D_C = 16, 4, 8, 5, 12


def tiny_model_config(**kw) -> PolicyModelConfig:
    base = dict(
        hidden_size=16,
        num_layers=2,
        num_heads=2,
        dropout=0.0,
        projector_hidden=16,
        time_frequency_dim=16,
    )
    base.update(kw)
    return PolicyModelConfig(**base)


def shapes(motifs: bool = True, robots=None) -> PolicyShapes:
    p_max, a_max = padded_dims()
    return PolicyShapes(
        robots=list(robots or list_embodiments()),
        action_horizon=H_A,
        action_dim_max=a_max,
        proprio_dim_max=p_max,
        context_dim=D_C,
        motif_dim=D_E if motifs else 0,
        num_motifs=M if motifs else 0,
    )


def stage3_batch(B=6, seed=0, robot_ids=None) -> TensorDict:
    """A Stage III batch with its conditioning already attached (as the frozen Stage II would)."""
    g = torch.Generator().manual_seed(seed)
    p_mask, a_mask = dim_mask_tables()
    rid = torch.as_tensor(robot_ids if robot_ids is not None else [i % 3 for i in range(B)])
    B = rid.shape[0]
    p_max, a_max = p_mask.shape[1], a_mask.shape[1]
    chunk_mask = torch.ones(B, H_A, dtype=torch.bool)
    chunk_mask[0, 10:] = False
    ctx_mask = torch.ones(B, N_C, dtype=torch.bool)
    ctx_mask[1, 3:] = False
    return TensorDict(
        {
            keys.PROPRIO: torch.randn(B, p_max, generator=g) * p_mask[rid],
            keys.PROPRIO_DIM_MASK: p_mask[rid],
            keys.ACTION_CHUNK: torch.randn(B, H_A, a_max, generator=g).clamp(-1, 1)
            * a_mask[rid][:, None],
            keys.ACTION_CHUNK_MASK: chunk_mask,
            keys.ACTION_DIM_MASK: a_mask[rid],
            keys.ROBOT_ID: rid,
            keys.MOTIF_Z_Q: torch.randn(B, M, D_E, generator=g),
            keys.CONTEXT_TOKENS: torch.randn(B, N_C, D_C, generator=g),
            keys.CONTEXT_MASK: ctx_mask,
        },
        batch_size=[B],
    )


# -- real (tiny) Stage I tokenizer, Stage II context encoder + predictor, a synthetic dataset --
ALLOCATION = {r: {"PushCube": "full", "PickCube": "few"} for r in ("panda", "xarm6", "widowxai")}


def tiny_conditioning(seed: int = 0, codebook_size: int = 16, cnn_cameras=None, image_size=16):
    """Tiny frozen Stage I/II modules; ``cnn_cameras`` swaps the task-state context for a small
    CNN over those cameras (``image_size`` pixels, 4 channels), as ``vision=cnn`` recipes have."""
    from motif_rl.config import TokenizerModelConfig
    from motif_rl.config.predictor import EncoderConfig, PerceiverConfig
    from motif_rl.encoders import build_context_encoder
    from motif_rl.policy.conditioning import Conditioning
    from motif_rl.predictor.model import MotifPredictor
    from motif_rl.tokenizer.model import MotifTokenizer

    torch.manual_seed(seed)
    tok = MotifTokenizer(
        TokenizerModelConfig(
            d_model=16,
            latent_dim=D_E,
            encoder_layers=1,
            decoder_layers=1,
            num_heads=2,
            codebook_size=codebook_size,
            dropout=0.0,
            discriminator_hidden=16,
        ),
        32,
    )
    context = build_context_encoder(
        EncoderConfig(
            state=not cnn_cameras,
            vision="cnn" if cnn_cameras else "none",
            **(
                {"cameras": list(cnn_cameras), "image_size": image_size, "cnn_channels": 4}
                if cnn_cameras
                else {}
            ),
            language="fixed",
            fixed_dim=8,
            context_dim=D_C,
            state_hidden=16,
        )
    )
    predictor = MotifPredictor(
        PerceiverConfig(dim=16, depth=1, heads=2, dim_head=8, num_latents=tok.num_tokens), D_C, D_E
    )
    return Conditioning(
        context=context,
        predictor=predictor,
        tokenizer=tok,
        source={"predictor_checkpoint": "(test)"},
    )


def make_synthetic_sources(root, rgb: bool = False):
    """(train, val) Stage III sources of a tiny synthetic dataset written under ``root`` (with
    16 x 16 base-camera images when ``rgb``); one source serves as both."""
    from motif_rl.config import DataConfig
    from motif_rl.data.buffer import load_demonstrations
    from motif_rl.data.sources import WindowSource
    from motif_rl.data.split import SplitSpec
    from motif_rl.data.synthetic import write_synthetic_dataset

    write_synthetic_dataset(
        root / "demos",
        robots=list(ALLOCATION),
        tasks=["PushCube", "PickCube"],
        episodes_per_pair=2,
        min_steps=30,
        max_steps=40,
        seed=0,
        rgb=rgb,
    )
    ds = load_demonstrations(
        root / "demos",
        SplitSpec(allocation=ALLOCATION, shots=1, full_demos=2),
        cache_root=root / "cache",
        progress=False,
    )
    data = DataConfig(allocation=ALLOCATION, window_size=32, action_horizon=H_A, ktc=True)
    src = WindowSource(ds, data, "policy")
    return src, src


@pytest.fixture(scope="session")
def synthetic_sources(tmp_path_factory):
    return make_synthetic_sources(tmp_path_factory.mktemp("policy-data"))


def flow_sampler(actor):
    """The FlowSampler inside a deployed actor (wherever the chunk-noise / own-encoder modules put
    it)."""
    from motif_rl.policy.modules import FlowSampler

    return next(m for m in actor.modules() if isinstance(m, FlowSampler))
