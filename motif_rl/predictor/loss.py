"""Stage II objective L2 = 1/M sum_m || z-hat_m - sg(z_m) ||^2 (paper §4.2), as a loss module.

The target z = E_phi(pose window from t) comes from the FROZEN Stage I encoder (no grad,
eval mode whatever ``.train()`` says); batch-mean of the per-window L2.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn

from motif_rl import keys
from motif_rl.encoders.context import ContextEncoder, make_context_module
from motif_rl.predictor.model import MotifPredictor
from motif_rl.predictor.modules import make_predictor_module


class MotifPredictorLoss(nn.Module):
    """``forward(batch) -> TensorDict(loss_pred, mse)``; ``batch`` holds the context inputs + the
    pose window.

    After a call, ``last_batch`` (the batch with CONTEXT_*, MOTIF_PRED, MOTIF_Z_E) is kept for
    metrics.
    """

    def __init__(self, context: ContextEncoder, predictor: MotifPredictor, tokenizer: nn.Module):
        super().__init__()
        from motif_rl.tokenizer.modules import make_encoder_module

        if (
            predictor.num_tokens != tokenizer.cfg.num_tokens
            or predictor.latent_dim != tokenizer.cfg.latent_dim
        ):
            raise ValueError(
                f"predictor outputs (M={predictor.num_tokens}, d_e={predictor.latent_dim}) but the "
                f"tokenizer has (M={tokenizer.cfg.num_tokens}, d_e={tokenizer.cfg.latent_dim})"
            )
        self.context, self.predictor, self.tokenizer = (
            context,
            predictor,
            tokenizer.requires_grad_(False).eval(),
        )
        self.context_module = make_context_module(context)
        self.predictor_module = make_predictor_module(predictor)
        self.target_module = make_encoder_module(tokenizer)

    def train(self, mode: bool = True):
        super().train(mode)
        self.tokenizer.eval()  # Stage I stays frozen (no dropout, no codebook upkeep)
        return self

    def forward(self, batch: TensorDictBase) -> TensorDict:
        td = batch.copy()  # shallow: the caller's batch is not written to
        with torch.no_grad():
            z = self.target_module(td).get(keys.MOTIF_Z_E)  # (B, M, d_e) target
        z_hat = self.predictor_module(self.context_module(td)).get(keys.MOTIF_PRED)  # (B, M, d_e)
        sq = (z_hat - z.detach()).pow(2)
        self.last_batch = td
        return TensorDict(
            {"loss_pred": sq.sum(-1).mean(), "mse": sq.mean().detach()}, batch_size=[]
        )
