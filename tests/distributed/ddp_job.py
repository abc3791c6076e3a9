"""A 2-rank torchrun job for tests/distributed/test_ddp_training.py (not collected by pytest).

    python -m torch.distributed.run --standalone --nproc-per-node 2 \\
        tests/distributed/ddp_job.py ROOT

Every rank runs each stage for a few steps on a tiny synthetic recipe (gloo, CPU) and writes
``ROOT/report_rank<r>.json``: for each stage, a sha256 of the trained parameters (read from the
optimiser the loop built), of the same parameters at the start, and of the first training batch.
Each stage gets ``ROOT/<stage>/rank<r>`` as its run dir, so rank 1's folder must stay absent.
It also runs a DDP resume (shared run dirs) and the first-step gradient of 2 ranks x B/2.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parent
TINY_TOKENIZER = [
    "tokenizer.model.d_model=16",
    "tokenizer.model.latent_dim=8",
    "tokenizer.model.encoder_layers=1",
    "tokenizer.model.decoder_layers=1",
    "tokenizer.model.num_heads=2",
    "tokenizer.model.codebook_size=16",
    "tokenizer.model.discriminator_hidden=16",
    "tokenizer.model.reinit_every=1",
    "tokenizer.train.batch_size=8",
    "tokenizer.train.log_every=1",
    "tokenizer.train.val_batches=1",
]
TINY_PREDICTOR = [
    "predictor.model.dim=16",
    "predictor.model.depth=1",
    "predictor.model.heads=2",
    "predictor.model.dim_head=8",
    "predictor.encoders.context_dim=16",
    "predictor.encoders.state_hidden=16",
    "predictor.encoders.fixed_dim=8",
    "predictor.train.batch_size=8",
    "predictor.train.log_every=1",
    "predictor.train.val_batches=1",
    "predictor.eval_windows=16",
    "predictor.train.max_steps=2",
]
TINY_POLICY = [
    "policy.model.hidden_size=16",
    "policy.model.num_layers=1",
    "policy.model.num_heads=2",
    "policy.model.projector_hidden=16",
    "policy.model.time_frequency_dim=16",
    "policy.train.batch_size=8",
    "policy.train.log_every=1",
    "policy.train.val_batches=1",
    "policy.train.max_steps=2",
]
RECIPE = """base: cpu
name: tiny
data:
  source: synthetic
  allocation:
    panda: {PushCube: full, PickCube: few}
    xarm6: {PushCube: full, PickCube: full}
  shots: 1
  full_demos: 3
  val_fraction: 0.34
  synthetic_min_steps: 20
  synthetic_max_steps: 30
"""
EQUIVALENCE_BATCH = 8  # windows of the single-rank reference; each of 2 ranks takes half


def params_sha(params) -> str:
    h = hashlib.sha256()
    for p in params:
        h.update(p.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()


class Spy:
    """Records the optimiser each loop builds (its parameters, hashed at the start) and the first
    training batch each loss module sees (spies only: the loops run unchanged)."""

    def __init__(self):
        self.optimizer, self.start_sha, self.first_batch = None, None, None
        spy, AdamW = self, torch.optim.AdamW

        class RecordingAdamW(AdamW):
            def __init__(self, params, *args, **kwargs):
                super().__init__(params, *args, **kwargs)
                spy.optimizer, spy.start_sha, spy.first_batch = (
                    self,
                    params_sha(self._params()),
                    None,
                )

            def _params(self):
                return [p for g in self.param_groups for p in g["params"]]

        torch.optim.AdamW = RecordingAdamW

    def watch(self, loss_cls, key) -> None:
        spy, forward = self, loss_cls.forward

        def recording_forward(module, td, *args, **kwargs):
            if module.training and spy.first_batch is None:
                spy.first_batch = params_sha([td.get(key).float()])
            return forward(module, td, *args, **kwargs)

        loss_cls.forward = recording_forward

    def report(self, final) -> dict:
        return {
            "final": str(final),
            "start_sha": self.start_sha,
            "end_sha": params_sha(self.optimizer._params()),
            "first_batch": self.first_batch,
        }


def equivalence_setup():
    """(tokenizer loss module, batch of EQUIVALENCE_BATCH windows): the same on every rank and in
    the test process. Eval mode (no codebook upkeep), no InfoNCE (it couples the windows of a
    batch) and full masks, so the loss is a plain mean over windows."""
    sys.path.insert(0, str(HERE.parent / "train"))
    from toy_windows import ToyWindowSource

    from motif_rl import keys
    from motif_rl.config import load_recipe
    from motif_rl.tokenizer.discriminator import EmbodimentDiscriminator
    from motif_rl.tokenizer.loss import MotifTokenizerLoss
    from motif_rl.tokenizer.model import MotifTokenizer

    cfg = load_recipe("cpu", TINY_TOKENIZER + ["tokenizer.loss.use_nce=false"])
    torch.manual_seed(0)
    tok = MotifTokenizer(cfg.tokenizer.model, cfg.data.window_size)
    loss = MotifTokenizerLoss(
        tok, EmbodimentDiscriminator.from_config(cfg.tokenizer.model), cfg.tokenizer.loss
    ).eval()
    batch = ToyWindowSource().sample(EQUIVALENCE_BATCH, torch.Generator().manual_seed(7))
    batch.set(keys.WINDOW_MASK, torch.ones_like(batch.get(keys.WINDOW_MASK)))
    return loss, batch


def main(root: Path) -> None:
    torch.set_num_threads(1)
    from motif_rl import keys
    from motif_rl.baselines.diffusion_policy import DiffusionLoss
    from motif_rl.config import apply_overrides, load_recipe, load_recipe_sections
    from motif_rl.distributed import DistContext, shutdown, wrap_ddp
    from motif_rl.policy.conditioning import load_conditioning
    from motif_rl.policy.loss import FlowPolicyLoss
    from motif_rl.predictor.loss import MotifPredictorLoss
    from motif_rl.tokenizer.loss import MotifTokenizerLoss, total_loss
    from motif_rl.train.diffusion_policy import train_diffusion_policy
    from motif_rl.train.policy import train_policy
    from motif_rl.train.predictor import train_predictor
    from motif_rl.train.tokenizer import train_tokenizer

    ctx = DistContext.from_env("cpu")
    rank, recipe = ctx.rank, str(root / "tiny.yaml")
    spy = Spy()
    spy.watch(MotifTokenizerLoss, keys.POSE_WINDOW)
    spy.watch(MotifPredictorLoss, keys.POSE_WINDOW)
    spy.watch(FlowPolicyLoss, keys.ACTION_CHUNK)
    spy.watch(DiffusionLoss, keys.ACTION_CHUNK)
    report = {"rank": rank, "world_size": ctx.world_size}

    # Stage I, II, III and the DP baseline: each rank gets its own run dir (rank 1's stays empty).
    cfg = load_recipe(recipe, TINY_TOKENIZER + ["tokenizer.train.max_steps=3"])
    tok = train_tokenizer(cfg, root / "tokenizer" / f"rank{rank}", progress=False)
    report["tokenizer"] = spy.report(tok)
    cfg = load_recipe(recipe, TINY_TOKENIZER + TINY_PREDICTOR)
    pcfg = cfg.predictor
    pred = train_predictor(
        cfg, pcfg, root / "predictor" / f"rank{rank}", tokenizer_checkpoint=tok, progress=False
    )
    report["predictor"] = spy.report(pred)
    cfg = load_recipe(recipe, TINY_POLICY)
    pcfg = cfg.policy
    pol = train_policy(
        cfg, pcfg, load_conditioning(pred), root / "policy" / f"rank{rank}", progress=False
    )
    report["policy"] = spy.report(pol)
    dcfg = apply_overrides(
        load_recipe_sections("cpu")[1],
        [
            "hidden_size=16",
            "num_layers=1",
            "num_heads=2",
            "train.batch_size=8",
            "train.max_steps=2",
            "train.log_every=1",
            "train.val_batches=1",
        ],
    )
    dp = train_diffusion_policy(
        load_recipe(recipe), dcfg, root / "baseline_dp" / f"rank{rank}", progress=False
    )
    report["baseline_dp"] = spy.report(dp)

    # Resume under DDP (shared run dirs, as torchrun users have): 4 steps straight vs 2 steps +
    # resume to 4.
    def resume_cfg(steps):
        return load_recipe(
            recipe,
            TINY_TOKENIZER
            + [
                f"tokenizer.train.max_steps={steps}",
                "tokenizer.train.checkpoint_every=2",
                "tokenizer.model.dropout=0.1",
            ],
        )

    report["resume_straight"] = str(
        train_tokenizer(resume_cfg(4), root / "resume_a", progress=False)
    )
    train_tokenizer(resume_cfg(2), root / "resume_b", progress=False)
    report["resume_resumed"] = str(
        train_tokenizer(resume_cfg(4), root / "resume_b", resume=True, progress=False)
    )

    # First step of 2 ranks x B/2 through wrap_ddp; the test compares it with 1 rank x B.
    loss_module, batch = equivalence_setup()
    half = EQUIVALENCE_BATCH // ctx.world_size
    ddp_loss = wrap_ddp(
        loss_module, ctx, find_unused_parameters=False
    )  # keep it alive until backward: its reducer averages the gradients
    loss = total_loss(ddp_loss(batch[rank * half : (rank + 1) * half]))
    loss.backward()
    report["equivalence_loss"] = float(loss.detach())
    if ctx.is_main:
        from safetensors.torch import save_file

        save_file(
            {
                n: p.grad.contiguous()
                for n, p in loss_module.named_parameters()
                if p.grad is not None
            },
            str(root / "ddp_grads.safetensors"),
        )
    (root / f"report_rank{rank}.json").write_text(json.dumps(report, indent=2))
    del ddp_loss  # before the group goes (see motif_rl.distributed.shutdown)
    ctx.barrier()
    shutdown()


if __name__ == "__main__":
    main(Path(sys.argv[1]))
