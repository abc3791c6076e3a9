import pytest
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.config import TokenizerModelConfig


def tiny_model_config(**kw) -> TokenizerModelConfig:
    base = dict(
        d_model=16,
        latent_dim=8,
        encoder_layers=1,
        decoder_layers=1,
        num_heads=2,
        codebook_size=16,
        dropout=0.0,
        discriminator_hidden=16,
        discriminator_depth=1,
    )
    base.update(kw)
    return TokenizerModelConfig(**base)


def window_batch(B=6, H=32, D=9, seed=0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    start = torch.rand(B, 1, generator=g) * 0.5
    mask = torch.ones(B, H, dtype=torch.bool)
    mask[0, 20:] = False
    return TensorDict(
        {
            keys.POSE_WINDOW: torch.randn(B, H, D, generator=g),
            keys.WINDOW_PROGRESS: (start + torch.arange(H) / 100).clamp(max=1.0),
            keys.WINDOW_MASK: mask,
            keys.ROBOT_ID: torch.arange(B) % 3,
            keys.TASK_ID: torch.arange(B) % 2,
            keys.INSTRUCTION_ID: torch.arange(B) % 2,
        },
        batch_size=[B],
    )


@pytest.fixture
def tiny_cfg():
    return tiny_model_config()


@pytest.fixture
def batch():
    return window_batch()
