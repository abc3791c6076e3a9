"""Stage I objective as a TorchRL loss module: a TensorDict of ``loss_*`` terms (sum them to train).

    L1 = ||x - x_hat||^2 + ||sg(z_e) - z_q||^2 + beta ||z_e - sg(z_q)||^2        (L_vq)
       + lambda_nce * L_nce                                                       (alignment)
       + lambda_adv * L_adv, through a GRL so the encoder gets -lambda_adv dL_adv  (adversary)

Conventions (the paper leaves them open):
- squared norms are means over elements; the reconstruction term is averaged over real
  steps only (``WINDOW_MASK``) and computed on standardised poses (the tokenizer's
  ``pose_mean`` / ``pose_std``), so all 9 pose dims weigh the same;
- L_nce's progress p_i of a window is the mean progress of its real steps (the window's
  centre in the demonstration), its label l_i the instruction id (``nce_label``), and the
  anchor set A holds the windows with at least one other window of the same label in the
  batch (for the others the numerator is empty);
- L_adv is the discriminator's cross-entropy averaged over the M tokens and the batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from torchrl.objectives import LossModule

from motif_rl import keys
from motif_rl.config import TokenizerLossConfig
from motif_rl.nn import codebook_perplexity
from motif_rl.tokenizer.discriminator import EmbodimentDiscriminator
from motif_rl.tokenizer.model import MotifTokenizer
from motif_rl.tokenizer.modules import make_discriminator_module, make_tokenizer_module


def masked_mse(x: torch.Tensor, x_hat: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of (x - x_hat)^2 over the real steps: x, x_hat (B, T, D), mask (B, T) bool."""
    w = mask[..., None].to(x.dtype)
    return ((x - x_hat).pow(2) * w).sum() / (w.sum() * x.shape[-1]).clamp_min(1.0)


def codebook_loss(z_e: torch.Tensor, z_q: torch.Tensor) -> torch.Tensor:
    """||sg(z_e) - z_q||^2 (mean): moves the codebook towards the encoder outputs."""
    return F.mse_loss(z_q, z_e.detach())


def commitment_loss(z_e: torch.Tensor, z_q: torch.Tensor) -> torch.Tensor:
    """||z_e - sg(z_q)||^2 (mean, not yet times beta): keeps the encoder near its codes."""
    return F.mse_loss(z_e, z_q.detach())


def segment_embeddings(z_e: torch.Tensor) -> torch.Tensor:
    """(B, M, d_e) tokens -> (B, d_e) unit-norm mean-pooled segment embeddings e_hat."""
    return F.normalize(z_e.mean(dim=1), dim=-1)


def window_progress(progress: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(B, T) per-step progress -> (B,) mean progress of the real steps."""
    w = mask.to(progress.dtype)
    return (progress * w).sum(1) / w.sum(1).clamp_min(1.0)


def progress_soft_infonce(
    emb: torch.Tensor,
    labels: torch.Tensor,
    progress: torch.Tensor,
    sigma: float,
    temperature: float,
) -> torch.Tensor:
    """The paper's progress-weighted soft InfoNCE.

    L = -1/|A| sum_{i in A} log [ sum_{j != i} w_ij exp(e_i.e_j / gamma)
                                  / sum_{k != i} exp(e_i.e_k / gamma) ],
    w_ij = 1[l_i = l_j] exp(-(|p_i - p_j| / sigma)^2). emb (B, E) unit-norm, labels (B,),
    progress (B,). Computed in log space (log w_ij = -(dp / sigma)^2) for stability.
    """
    B = emb.shape[0]
    sim = emb @ emb.t() / temperature  # (B, B)
    eye = torch.eye(B, dtype=torch.bool, device=emb.device)
    same = (labels[:, None] == labels[None, :]) & ~eye
    log_w = -((progress[:, None] - progress[None, :]).abs() / sigma).pow(2)
    log_num = torch.logsumexp((log_w + sim).masked_fill(~same, float("-inf")), dim=1)
    log_den = torch.logsumexp(sim.masked_fill(eye, float("-inf")), dim=1)
    anchors = same.any(dim=1)
    if not bool(anchors.any()):
        return sim.sum() * 0.0  # no pair shares a label: nothing to align (keeps the graph)
    return -(log_num - log_den)[anchors].mean()


def embodiment_adversarial_loss(
    logits: torch.Tensor, robot_id: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """-1/M sum_m log D(y | z_m), averaged over the batch; logits (B, M, R), robot_id (B,).

    Returns (cross-entropy, accuracy over all tokens).
    """
    B, M, R = logits.shape
    target = robot_id.long()[:, None].expand(B, M)
    ce = F.cross_entropy(logits.reshape(B * M, R), target.reshape(-1))
    acc = (logits.argmax(-1) == target).float().mean()
    return ce, acc


class MotifTokenizerLoss(LossModule):
    """Runs the tokenizer (and discriminator) on a window batch and returns the Stage I terms.

    Output keys: ``loss_recon``, ``loss_codebook``, ``loss_commitment`` (beta-weighted),
    ``loss_nce`` (lambda-weighted, if on), ``loss_adv`` (lambda-weighted, if on), and detached
    diagnostics ``recon_mse``, ``nce``, ``adv_ce``, ``disc_accuracy``, ``perplexity``,
    ``dead_codes``.
    """

    @dataclass
    class _AcceptedKeys:
        pose_window: str = keys.POSE_WINDOW
        window_progress: str = keys.WINDOW_PROGRESS
        window_mask: str = keys.WINDOW_MASK
        robot_id: str = keys.ROBOT_ID
        instruction_id: str = keys.INSTRUCTION_ID
        task_id: str = keys.TASK_ID

    def __init__(
        self,
        tokenizer: MotifTokenizer,
        discriminator: EmbodimentDiscriminator | None,
        cfg: TokenizerLossConfig,
        robots: list[str] | None = None,
    ):
        """``robots``: the discriminator's classes by name (class i = ``robots[i]``, see
        ``config.tokenizer.discriminator_classes``); None = class i is ``robot_id`` i."""
        super().__init__()
        if cfg.use_adv and discriminator is None:
            raise ValueError("tokenizer.loss.use_adv=true needs an EmbodimentDiscriminator")
        from motif_rl.embodiment import list_embodiments

        table = list_embodiments()
        self.robots = list(robots) if robots is not None else table[: _classes(discriminator)]
        if discriminator is not None and len(self.robots) != discriminator.num_classes:
            raise ValueError(
                f"the discriminator has {discriminator.num_classes} classes but {len(self.robots)}"
                f" robots were given ({', '.join(self.robots)}): build it with "
                "num_embodiments=len(robots)"
            )
        # robot_id (this process's robot table) -> discriminator class, -1 = not a class
        self.register_buffer(
            "class_of",
            torch.tensor([self.robots.index(n) if n in self.robots else -1 for n in table]),
            persistent=False,
        )
        self.cfg = cfg
        self.tokenizer = tokenizer
        self.tokenizer_module = make_tokenizer_module(tokenizer)
        self.discriminator = discriminator
        self.discriminator_module = (
            make_discriminator_module(discriminator) if discriminator is not None else None
        )

    def classes(self, robot_id: torch.Tensor) -> torch.Tensor:
        """Discriminator targets (B,) of ``robot_id`` (B,); a robot that is not a class fails
        naming it (a window of a robot outside the training data's robots)."""
        cls = self.class_of.to(robot_id.device)[robot_id.long()]
        if bool((cls < 0).any()):
            from motif_rl.embodiment import list_embodiments

            bad = sorted({list_embodiments()[int(r)] for r in robot_id[cls < 0].tolist()})
            raise ValueError(
                f"windows of robot(s) {', '.join(bad)} reached the embodiment discriminator, "
                f"whose classes are {', '.join(self.robots)} (the robots of data.allocation)"
            )
        return cls

    def _forward_value_estimator_keys(self, **kwargs) -> None:  # no value estimator here
        pass

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        k, cfg = self.tensor_keys, self.cfg
        td = self.tokenizer_module(tensordict.copy())
        x, mask = td.get(k.pose_window), td.get(k.window_mask).bool()
        z_e, z_q, codes = td.get(keys.MOTIF_Z_E), td.get(keys.MOTIF_Z_Q), td.get(keys.MOTIF_CODES)
        recon = td.get(keys.POSE_WINDOW_RECON)
        tok = self.tokenizer
        out = {
            "loss_recon": masked_mse(tok.normalize(x), tok.normalize(recon), mask),
            "loss_codebook": codebook_loss(z_e, z_q),
            "loss_commitment": cfg.beta * commitment_loss(z_e, z_q),
        }
        with torch.no_grad():
            out["recon_mse"] = masked_mse(x, recon, mask)  # canonical units
            out["perplexity"] = codebook_perplexity(codes, tok.quantizer.num_codes)
            out["dead_codes"] = tok.quantizer.dead_codes().sum().float()
        if cfg.use_nce:
            labels = td.get(k.instruction_id if cfg.nce_label == "instruction" else k.task_id)
            p = window_progress(td.get(k.window_progress), mask)
            nce = progress_soft_infonce(
                segment_embeddings(z_e), labels.reshape(-1), p, cfg.nce_sigma, cfg.nce_temperature
            )
            out["loss_nce"] = cfg.lambda_nce * nce
            out["nce"] = nce.detach()
        if cfg.use_adv:
            td = self.discriminator_module(td)
            ce, acc = embodiment_adversarial_loss(
                td.get(keys.EMBODIMENT_LOGITS), self.classes(td.get(k.robot_id).reshape(-1))
            )
            out["loss_adv"] = cfg.lambda_adv * ce
            out["adv_ce"] = ce.detach()
            out["disc_accuracy"] = acc
        return TensorDict(out, batch_size=[])


def _classes(discriminator: EmbodimentDiscriminator | None) -> int | None:
    return None if discriminator is None else discriminator.num_classes


def total_loss(loss_td: TensorDictBase) -> torch.Tensor:
    """Sum of the ``loss_*`` entries (TorchRL convention)."""
    return sum(v for name, v in loss_td.items() if name.startswith("loss_"))
