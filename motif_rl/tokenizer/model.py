"""Stage I VQ-VAE: pose window (B, H_s, D) -> M motif tokens -> codebook -> reconstruction.

D = ``cfg.step_dim``: 9 KTC pose values, 10 with ``tokenizer.model.gripper_channel``.

Encoder::

    x (B, H_s, D) --Linear--> (B, H_s, d) + PE(progress) --local attn x L--> (B, H_s, d)
        --Conv1d(k=5, s=2)--GELU--Conv1d(k=3, s=1)--> z_e (B, M, d_e)        H_s=32 -> M=16

Decoder (mirror)::

    z_q (B, M, d_e) --ConvT1d(k=3, s=1)--GELU--ConvT1d(k=5, s=2)--> (B, H_s, d) + PE(progress)
        --local attn x L--> --Linear--> x_hat (B, H_s, D)

Inputs are standardised with per-dimension statistics held as buffers (``pose_mean``,
``pose_std``; set from training windows with :meth:`MotifTokenizer.set_normalization`),
so a frozen tokenizer takes raw canonical windows. Padded steps (``mask`` False) enter the
encoder as a learned pad vector instead of their pose.
"""

from __future__ import annotations

import torch
from torch import nn

from motif_rl.config import TokenizerModelConfig
from motif_rl.config.tokenizer import conv_output_length
from motif_rl.nn import LocalAttentionTransformer, ProgressPositionalEncoding, VectorQuantizer


def _conv_lengths(window_size: int, kernels: list[int], strides: list[int]) -> list[int]:
    lengths = [window_size]
    for k, s in zip(kernels, strides):
        lengths.append(conv_output_length(lengths[-1], [k], [s]))
    return lengths  # [H_s, L_1, ..., M]


class MotifEncoder(nn.Module):
    """(B, H_s, step_dim) standardised poses + (B, H_s) progress + (B, H_s) mask
    -> z_e (B, M, d_e)."""

    def __init__(self, cfg: TokenizerModelConfig, window_size: int):
        super().__init__()
        self.input_proj = nn.Linear(cfg.step_dim, cfg.d_model)
        self.pad_embedding = nn.Parameter(torch.zeros(cfg.d_model))
        self.position = ProgressPositionalEncoding(cfg.d_model, max_len=window_size)
        self.transformer = LocalAttentionTransformer(
            cfg.d_model,
            cfg.encoder_layers,
            cfg.num_heads,
            cfg.local_neighborhood,
            cfg.dropout,
            cfg.ff_mult,
        )
        layers: list[nn.Module] = []
        n = len(cfg.conv_kernels)
        for i, (k, s) in enumerate(zip(cfg.conv_kernels, cfg.conv_strides)):
            out = cfg.latent_dim if i == n - 1 else cfg.d_model
            layers.append(nn.Conv1d(cfg.d_model, out, k, stride=s, padding=k // 2))
            if i < n - 1:
                layers.append(nn.GELU())
        self.downsample = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor, progress: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        h = self.input_proj(x)  # (B, H_s, d)
        h = torch.where(mask[..., None], h, self.pad_embedding)
        h = self.transformer(h + self.position(progress))  # (B, H_s, d)
        return self.downsample(h.transpose(1, 2)).transpose(1, 2)  # (B, M, d_e)


class MotifDecoder(nn.Module):
    """z_q (B, M, d_e) + (B, H_s) progress -> standardised reconstruction (B, H_s, step_dim)."""

    def __init__(self, cfg: TokenizerModelConfig, window_size: int):
        super().__init__()
        lengths = _conv_lengths(window_size, cfg.conv_kernels, cfg.conv_strides)
        layers: list[nn.Module] = []
        n = len(cfg.conv_kernels)
        for j, i in enumerate(reversed(range(n))):  # undo conv i: lengths[i + 1] -> lengths[i]
            k, s = cfg.conv_kernels[i], cfg.conv_strides[i]
            natural = (lengths[i + 1] - 1) * s - 2 * (k // 2) + k
            inp = cfg.latent_dim if j == 0 else cfg.d_model
            layers.append(
                nn.ConvTranspose1d(
                    inp,
                    cfg.d_model,
                    k,
                    stride=s,
                    padding=k // 2,
                    output_padding=lengths[i] - natural,
                )
            )
            if j < n - 1:
                layers.append(nn.GELU())
        self.upsample = nn.Sequential(*layers)
        self.position = ProgressPositionalEncoding(cfg.d_model, max_len=window_size)
        self.transformer = LocalAttentionTransformer(
            cfg.d_model,
            cfg.decoder_layers,
            cfg.num_heads,
            cfg.local_neighborhood,
            cfg.dropout,
            cfg.ff_mult,
        )
        self.output_proj = nn.Linear(cfg.d_model, cfg.step_dim)

    def forward(self, z_q: torch.Tensor, progress: torch.Tensor) -> torch.Tensor:
        h = self.upsample(z_q.transpose(1, 2)).transpose(1, 2)  # (B, H_s, d)
        h = self.transformer(h + self.position(progress))
        return self.output_proj(h)  # (B, H_s, step_dim)


class MotifTokenizer(nn.Module):
    """The Stage I VQ-VAE. ``forward(pose_window, progress, mask) -> (z_e, z_q, codes, recon)``.

    Shapes: pose_window (B, H_s, D) canonical units (D = cfg.step_dim: 9, or 10 with the gripper
    channel), progress (B, H_s) in [0, 1], mask (B, H_s) bool -> z_e (B, M, d_e), z_q (B, M, d_e)
    codebook vectors (gradient to the codebook), codes (B, M) int64, recon (B, H_s, D) canonical
    units (decoded from straight-through z_q).
    """

    def __init__(self, cfg: TokenizerModelConfig, window_size: int):
        super().__init__()
        self.cfg = cfg
        self.window_size = window_size
        self.num_tokens = conv_output_length(window_size, cfg.conv_kernels, cfg.conv_strides)
        if self.num_tokens != cfg.num_tokens:
            raise ValueError(
                f"conv stack gives {self.num_tokens} tokens from {window_size} steps, "
                f"config says num_tokens={cfg.num_tokens}"
            )
        self.encoder = MotifEncoder(cfg, window_size)
        self.quantizer = VectorQuantizer(
            cfg.codebook_size,
            cfg.latent_dim,
            dead_threshold=cfg.dead_code_threshold,
            reinit_every=cfg.reinit_every,
        )
        self.decoder = MotifDecoder(cfg, window_size)
        self.register_buffer("pose_mean", torch.zeros(cfg.step_dim))
        self.register_buffer("pose_std", torch.ones(cfg.step_dim))

    # -- normalisation ---------------------------------------------------------------------------
    @torch.no_grad()
    def set_normalization(
        self, mean: torch.Tensor, std: torch.Tensor, min_std: float = 1e-3
    ) -> None:
        """Store per-dimension statistics (step_dim,) of the training windows."""
        self.pose_mean.copy_(mean)
        self.pose_std.copy_(std.clamp_min(min_std))

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.pose_mean) / self.pose_std

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.pose_std + self.pose_mean

    # -- input checks ----------------------------------------------------------------------------
    def check_inputs(
        self, pose_window: torch.Tensor, progress: torch.Tensor, mask: torch.Tensor | None
    ) -> torch.Tensor:
        H, D, grip = self.window_size, self.cfg.step_dim, self.cfg.gripper_channel
        width = pose_window.shape[2] if pose_window.dim() == 3 else None
        if width != D and width in (self.cfg.pose_dim, self.cfg.pose_dim + 1):
            raise ValueError(  # the windows and the tokenizer disagree on the gripper channel
                f"pose_window has {width} values per step, this tokenizer takes {D}: it was "
                f"trained with tokenizer.model.gripper_channel={str(grip).lower()}; cut the "
                f"windows with tokenizer.model.gripper_channel={str(grip).lower()} or use a "
                "tokenizer trained with the other setting"
            )
        if pose_window.dim() != 3 or pose_window.shape[1:] != (H, D):
            raise ValueError(
                f"pose_window has shape {tuple(pose_window.shape)} but this tokenizer expects "
                f"(B, {H}, {D}) (H_s={H} steps x {D} = 3 canonical position + 6D rotation"
                f"{' + gripper' if grip else ''}): cut windows with data.window_size={H} and "
                f"tokenizer.model.gripper_channel={str(grip).lower()}, or train a tokenizer for "
                "your window shape"
            )
        if progress.shape != pose_window.shape[:2]:
            raise ValueError(
                f"window_progress has shape {tuple(progress.shape)}, "
                f"expected {tuple(pose_window.shape[:2])} (one progress value per step)"
            )
        if mask is None:
            return torch.ones(pose_window.shape[:2], dtype=torch.bool, device=pose_window.device)
        if mask.shape != pose_window.shape[:2]:
            raise ValueError(
                f"window_mask has shape {tuple(mask.shape)}, "
                f"expected {tuple(pose_window.shape[:2])}"
            )
        return mask.bool()

    # -- the three pieces ------------------------------------------------------------------------
    def encode(
        self, pose_window: torch.Tensor, progress: torch.Tensor, mask: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Canonical window -> z_e (B, M, d_e)."""
        mask = self.check_inputs(pose_window, progress, mask)
        return self.encoder(self.normalize(pose_window), progress, mask)

    def decode(self, z_q: torch.Tensor, progress: torch.Tensor) -> torch.Tensor:
        """Tokens (B, M, d_e) -> reconstruction (B, H_s, step_dim) in canonical units."""
        return self.denormalize(self.decoder(z_q, progress))

    def forward(
        self, pose_window: torch.Tensor, progress: torch.Tensor, mask: torch.Tensor | None = None
    ):
        z_e = self.encode(pose_window, progress, mask)
        z_q, z_q_st, codes = self.quantizer(z_e)
        recon = self.decode(z_q_st, progress)
        return z_e, z_q, codes, recon
