"""The 1-D temporal conditional U-Net of Diffusion Policy (Chi et al. 2023), a pure nn.Module.

    a_k (B, T, A) --> (B, A, T) channels-first
        down level i: 2 x ResBlock(FiLM) -> (B, C_i, T_i), skip; stride-2 conv (not the last)
        mid        : 2 x ResBlock(FiLM) at (B, C_last, T_last)
        up level i : concat skip -> 2 x ResBlock(FiLM) -> transposed conv (x 2 in time)
        final      : Conv1dBlock -> 1x1 conv -> (B, A, T) --> eps_hat (B, T, A)

    cond (B, C_cond) = [diffusion-step embedding (B, D_k), global condition (B, G)]
    FiLM in every ResBlock: h <- scale(cond) * h + bias(cond), per channel (broadcast over T)

Written from the two references' ``ConditionalUnet1D`` (same block structure, names and
defaults): ``haosulab/ManiSkill`` ``examples/baselines/diffusion_policy/diffusion_policy/
conditional_unet1d.py`` (the colab version ManiSkill's state baseline trains) and
``real-stanford/diffusion_policy`` ``diffusion_policy/model/diffusion/conditional_unet1d.py``
(``cond_predict_scale``; no local conditioning here: DP's low-dim setting conditions globally,
``obs_as_global_cond: True`` in ``config/train_diffusion_unet_lowdim_workspace.yaml``).
Kernel size 5 and GroupNorm groups 8 are both references' values; Mish activations throughout.
T must be divisible by 2 ** (len(down_dims) - 1) (each level but the last halves it).
"""

from __future__ import annotations

import math

import torch
from torch import nn


class SinusoidalPosEmb(nn.Module):
    """Diffusion step k (B,) -> (B, dim) [sin, cos] features (the references'
    ``SinusoidalPosEmb``)."""

    def __init__(self, dim: int):
        super().__init__()
        if dim < 4 or dim % 2:
            raise ValueError(f"the diffusion-step embedding needs an even dim >= 4, got {dim}")
        self.dim = dim

    def forward(self, k: torch.Tensor) -> torch.Tensor:
        half = self.dim // 2
        freq = torch.exp(
            torch.arange(half, device=k.device, dtype=torch.float32)
            * -(math.log(10000) / (half - 1))
        )
        arg = k.float()[:, None] * freq[None, :]
        return torch.cat([arg.sin(), arg.cos()], dim=-1)


class Conv1dBlock(nn.Sequential):
    """(B, C_in, T) -> Conv1d -> GroupNorm -> Mish -> (B, C_out, T)."""

    def __init__(self, c_in: int, c_out: int, kernel_size: int, n_groups: int = 8):
        super().__init__(
            nn.Conv1d(c_in, c_out, kernel_size, padding=kernel_size // 2),
            nn.GroupNorm(n_groups, c_out),
            nn.Mish(),
        )


class ConditionalResidualBlock1D(nn.Module):
    """(B, C_in, T), cond (B, C_cond) -> (B, C_out, T): two Conv1dBlocks, FiLM between them,
    plus a (1x1-projected) residual."""

    def __init__(
        self,
        c_in: int,
        c_out: int,
        cond_dim: int,
        kernel_size: int,
        n_groups: int,
        cond_predict_scale: bool = True,
    ):
        super().__init__()
        self.blocks = nn.ModuleList(
            [
                Conv1dBlock(c_in, c_out, kernel_size, n_groups),
                Conv1dBlock(c_out, c_out, kernel_size, n_groups),
            ]
        )
        self.c_out, self.cond_predict_scale = c_out, cond_predict_scale
        # FiLM (https://arxiv.org/abs/1709.07871): per-channel scale and bias from the condition
        self.cond_encoder = nn.Sequential(
            nn.Mish(), nn.Linear(cond_dim, c_out * (2 if cond_predict_scale else 1))
        )
        self.residual_conv = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        out = self.blocks[0](x)  # (B, C_out, T)
        embed = self.cond_encoder(cond)  # (B, 2 C_out) or (B, C_out)
        if self.cond_predict_scale:
            scale, bias = embed.reshape(embed.shape[0], 2, self.c_out, 1).unbind(1)
            out = scale * out + bias
        else:
            out = out + embed[:, :, None]
        return self.blocks[1](out) + self.residual_conv(x)


class ConditionalUnet1D(nn.Module):
    """``forward(sample (B, T, A), k (B,) or int, global_cond (B, G))`` -> (B, T, A).

    input_dim: A, the (padded) action dim. global_cond_dim: G (DP: obs_horizon x obs_dim).
    diffusion_step_embed_dim: D_k. down_dims: channels per level (its length = levels).
    """

    def __init__(
        self,
        input_dim: int,
        global_cond_dim: int,
        diffusion_step_embed_dim: int = 64,
        down_dims: tuple[int, ...] | list[int] = (64, 128, 256),
        kernel_size: int = 5,
        n_groups: int = 8,
        cond_predict_scale: bool = True,
    ):
        super().__init__()
        dims = [input_dim, *down_dims]
        dsed = diffusion_step_embed_dim
        self.diffusion_step_encoder = nn.Sequential(
            SinusoidalPosEmb(dsed), nn.Linear(dsed, dsed * 4), nn.Mish(), nn.Linear(dsed * 4, dsed)
        )
        cond_dim = dsed + global_cond_dim
        self.levels = len(down_dims)

        def block(c_in: int, c_out: int) -> ConditionalResidualBlock1D:
            return ConditionalResidualBlock1D(
                c_in, c_out, cond_dim, kernel_size, n_groups, cond_predict_scale
            )

        in_out = list(zip(dims[:-1], dims[1:]))
        self.down_modules = nn.ModuleList(
            nn.ModuleList(
                [
                    block(c_in, c_out),
                    block(c_out, c_out),
                    nn.Conv1d(c_out, c_out, 3, 2, 1) if i < len(in_out) - 1 else nn.Identity(),
                ]
            )
            for i, (c_in, c_out) in enumerate(in_out)
        )
        self.mid_modules = nn.ModuleList([block(dims[-1], dims[-1]), block(dims[-1], dims[-1])])
        # every up level doubles T back (the references' ``is_last`` is never true here)
        self.up_modules = nn.ModuleList(
            nn.ModuleList(
                [
                    block(c_out * 2, c_in),
                    block(c_in, c_in),
                    nn.ConvTranspose1d(c_in, c_in, 4, 2, 1),
                ]
            )
            for c_in, c_out in reversed(in_out[1:])
        )
        start = down_dims[0]
        self.final_conv = nn.Sequential(
            Conv1dBlock(start, start, kernel_size, n_groups), nn.Conv1d(start, input_dim, 1)
        )

    def forward(
        self, sample: torch.Tensor, timestep: torch.Tensor | int, global_cond: torch.Tensor
    ) -> torch.Tensor:
        B, T, _ = sample.shape
        if T % 2 ** (self.levels - 1):
            raise ValueError(
                f"the U-Net halves the horizon {self.levels - 1} times: T={T} must be divisible "
                f"by {2 ** (self.levels - 1)} (baseline_dp.pred_horizon)"
            )
        k = torch.as_tensor(timestep, device=sample.device).reshape(-1).expand(B)
        cond = torch.cat([self.diffusion_step_encoder(k), global_cond], dim=-1)  # (B, C_cond)
        x = sample.transpose(1, 2)  # (B, A, T)
        skips = []
        for res1, res2, down in self.down_modules:
            x = res2(res1(x, cond), cond)
            skips.append(x)
            x = down(x)
        for mid in self.mid_modules:
            x = mid(x, cond)
        for res1, res2, up in self.up_modules:
            x = up(res2(res1(torch.cat([x, skips.pop()], dim=1), cond), cond))
        return self.final_conv(x).transpose(1, 2)  # (B, T, A)
