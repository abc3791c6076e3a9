"""Stage II training loop: the multimodal motif predictor (paper Algorithm 1, Stage II).

Readable top to bottom: frozen Stage I tokenizer -> data -> context encoders + resampler +
loss -> optimiser + schedule -> the shared loop (``motif_rl.train.loop.fit``: resume, sample,
L2, backward, clip, step, log, validate, checkpoint) -> held-out metrics (Full vs Few) ->
``eval.json``.

    motif-rl train predictor --recipe cpu --tokenizer runs/cpu/tokenizer predictor.train.epochs=1

Reuses Stage I's machinery (``motif_rl.train``): checkpoint folders, resume state, warm-up +
cosine schedule, metrics CSV/TensorBoard, NaN guard. The tokenizer's weights are hashed
before training and checked at every checkpoint: Stage II never changes them.
"""

from __future__ import annotations

import time
from pathlib import Path

from motif_rl.checkpoint import (
    CheckpointError,
    load_state_checked,
)
from motif_rl.config import RecipeConfig
from motif_rl.config.overrides import to_dict
from motif_rl.config.predictor import PredictorStageConfig
from motif_rl.data.sources import make_sources
from motif_rl.encoders.factory import build_context_encoder
from motif_rl.encoders.frozen import state_sha256
from motif_rl.io import atomic_write_json
from motif_rl.predictor.loss import MotifPredictorLoss
from motif_rl.predictor.metrics import evaluate_predictor, format_metrics
from motif_rl.predictor.model import MotifPredictor
from motif_rl.rng import seed_everything
from motif_rl.train.loop import fit
from motif_rl.train.provenance import run_manifest
from motif_rl.train.setup import open_stage


class FrozenModuleChangedError(RuntimeError):
    """A module that Stage II must leave untouched (Stage I tokenizer, a pretrained backbone)
    changed."""


def load_frozen_tokenizer(path: str | Path, cfg: RecipeConfig, pcfg: PredictorStageConfig):
    """The Stage I tokenizer of checkpoint ``path``, frozen; checks M and d_e against the recipe."""
    from motif_rl.tokenizer.pretrained import load_tokenizer

    if not str(path):
        raise CheckpointError(
            "no tokenizer checkpoint: pass --tokenizer RUN_OR_CHECKPOINT_DIR (a Stage I run, e.g. "
            "runs/cpu/tokenizer) or set predictor.tokenizer_checkpoint"
        )
    tokenizer, _, ckpt = load_tokenizer(path, window_size=cfg.data.window_size)
    m, want = tokenizer.cfg, cfg.tokenizer.model
    bad = [
        f"{what}: {have} in the checkpoint, {exp} in this recipe ({key})"
        for what, have, exp, key in (
            ("d_e", m.latent_dim, want.latent_dim, "tokenizer.model.latent_dim"),
            ("M", m.num_tokens, want.num_tokens, "tokenizer.model.num_tokens"),
            ("M", m.num_tokens, pcfg.model.num_latents, "predictor.model.num_latents"),
            (
                "gripper channel",
                m.gripper_channel,
                want.gripper_channel,
                "tokenizer.model.gripper_channel",
            ),
        )
        if have != exp
    ]
    if bad:
        raise CheckpointError(
            f"tokenizer checkpoint {ckpt.path} does not fit this recipe:\n  "
            + "\n  ".join(bad)
            + (
                "\nuse the tokenizer trained with this recipe, or override those keys to the "
                "checkpoint's values"
            )
        )
    tokenizer.requires_grad_(False).eval()
    return tokenizer, ckpt


def frozen_fingerprints(tokenizer, context) -> dict[str, str]:
    """sha256 of every module Stage II must not change."""
    out = {"tokenizer": state_sha256(tokenizer)}
    for name, part in context.parts.items():
        image = getattr(part, "image_encoder", None)
        if image is not None and getattr(image, "frozen", False):
            out[f"context.{name}.backbone"] = state_sha256(
                image.backbone.module
            )  # = identity()["params_sha256"]
    return out


def check_frozen(before: dict[str, str], tokenizer, context) -> None:
    changed = [k for k, v in frozen_fingerprints(tokenizer, context).items() if before.get(k) != v]
    if changed:
        raise FrozenModuleChangedError(
            f"frozen modules changed during Stage II training: {changed} (their weights must stay "
            "as loaded; is something calling requires_grad_(True) on them?)"
        )


def run_config(cfg: RecipeConfig, pcfg: PredictorStageConfig, tokenizer) -> dict:
    """config.json of a predictor checkpoint: the recipe, its predictor section, the tokenizer's
    real sizes."""
    out = to_dict(cfg)
    out["tokenizer"]["model"] = to_dict(tokenizer.cfg)
    out["predictor"] = to_dict(pcfg)
    return out


def train_predictor(
    cfg: RecipeConfig,
    pcfg: PredictorStageConfig,
    out_dir: str | Path,
    tokenizer_checkpoint: str | Path | None = None,
    resume: bool = False,
    sources=None,
    progress: bool = True,
    context_kwargs: dict | None = None,
) -> Path:
    """Train Stage II; checkpoints + metrics + ``eval.json`` go to ``out_dir``. Returns the final
    checkpoint.

    sources: (train, held-out) window sources (default: from ``cfg.data``).
    context_kwargs: extra arguments of ``build_context_encoder`` (e.g. an already-built model).
    Under ``torchrun`` every rank calls this (DDP; rank 0 alone writes, see
    ``motif_rl.distributed``).
    """
    run = open_stage("predictor", "predictor", pcfg.train, cfg, out_dir, resume, progress)
    tcfg, device, dist_ctx = run.tcfg, run.device, run.dist_ctx

    # 1. The frozen Stage I tokenizer (target encoder E_phi + codebook C).
    tok_path = tokenizer_checkpoint or pcfg.tokenizer_checkpoint
    tokenizer, tok_ckpt = load_frozen_tokenizer(tok_path, cfg, pcfg)

    # 2. Data: observation at t + pose window from t; held-out windows for validation and metrics.
    enc = pcfg.encoders
    if sources is None:
        cameras = enc.cameras if enc.vision != "none" else None
        sources = dist_ctx.main_first(
            lambda: make_sources(
                cfg.data,
                "predictor",
                cameras,
                progress and run.is_main,
                tcfg.pair_balance,
                cfg.tokenizer.model.gripper_channel,
            )
        )
    train_src, val_src = sources
    generator = seed_everything(cfg.seed)

    # 3. Context encoders, resampler, loss. Stage I and pretrained backbones are fingerprinted.
    context = build_context_encoder(enc, **(context_kwargs or {}))
    predictor = MotifPredictor(pcfg.model, enc.context_dim, tokenizer.cfg.latent_dim)
    loss_module = MotifPredictorLoss(context, predictor, tokenizer).to(device)
    fingerprints = frozen_fingerprints(tokenizer, context)

    # 4. Optimiser over what Stage II trains (xi: resampler, projections, state/CNN encoders).
    #    An epoch is num_windows / (batch_size x ranks) steps.
    run.optimize([p for p in loss_module.parameters() if p.requires_grad], train_src.num_windows)
    config = run_config(cfg, pcfg, tokenizer)

    def save(step: int, train_state: dict) -> Path:
        check_frozen(fingerprints, tokenizer, context)
        state = {f"context.{k}": v for k, v in context.checkpoint_state().items()}
        state.update({f"predictor.{k}": v for k, v in predictor.state_dict().items()})
        state.update(
            {f"tokenizer.{k}": v for k, v in tokenizer.state_dict().items()}
        )  # frozen copy: self-contained inference
        manifest = run_manifest(
            "predictor",
            cfg,
            step=step,
            total_steps=run.total_steps,
            num_train_windows=train_src.num_windows,
            encoders=context.identity(),
            tokenizer={
                "checkpoint": str(tok_ckpt.path),
                "params_sha256": fingerprints["tokenizer"],
                "step": tok_ckpt.manifest.get("step"),
            },
            frozen_sha256=fingerprints,
            **run.manifest_fields(),
        )
        return run.ckpts.save(
            step,
            config=config,
            model_state=state,
            normalization={"pose_mean": tokenizer.pose_mean, "pose_std": tokenizer.pose_std},
            manifest=manifest,
            train_state=train_state,
        )

    def load_weights(ckpt, path) -> None:
        if ckpt.manifest["tokenizer"]["params_sha256"] != fingerprints["tokenizer"]:
            raise CheckpointError(
                f"--resume: {path} was trained against another tokenizer (weights hash differs "
                f"from {tok_ckpt.path}); resume with the same --tokenizer"
            )
        saved = ckpt.manifest.get("frozen_sha256", {})
        changed = [k for k, v in saved.items() if k != "tokenizer" and fingerprints.get(k) != v]
        if changed:  # e.g. the DINOv2 folder now holds other weights
            raise CheckpointError(
                f"--resume: {path} was trained with other frozen encoder weights "
                f"({', '.join(changed)}: sha256 differs from the weights loaded now); point "
                "predictor.encoders.vision_weights at the weights it was trained with, or start a "
                "new run in another --out"
            )
        context.load_checkpoint_state(ckpt.submodule_state("context"), str(path))
        load_state_checked(predictor, ckpt.submodule_state("predictor"), "predictor", path)

    def validate() -> dict[str, float]:
        val = evaluate_predictor(
            loss_module,
            val_src,
            cfg.data.allocation,
            num_windows=tcfg.val_batches * tcfg.batch_size,
            batch_size=tcfg.batch_size,
            seed=cfg.seed + 2,
            device=device,
        )
        return {f"val/{g}/{k}": v for g, m in val.items() for k, v in m.items() if k != "windows"}

    # 5-6. Resume (weights, optimiser, scheduler, step, RNGs; same config and same tokenizer
    #      weights) and the shared loop.
    t0 = time.perf_counter()
    final = fit(
        run,
        loss_module=loss_module,
        sources=(train_src, val_src),
        config=config,
        generator=generator,
        save=save,
        load_weights=load_weights,
        validate=validate,
        extra_resumable=("predictor.tokenizer_checkpoint", "predictor.eval_windows"),
    )

    # 7. Held-out metrics of the final model, Full vs Few pairs (rank 0; the others wait).
    check_frozen(fingerprints, tokenizer, context)
    if not dist_ctx.is_main:
        dist_ctx.barrier()
        return final
    metrics = evaluate_predictor(
        loss_module,
        val_src,
        cfg.data.allocation,
        num_windows=pcfg.eval_windows,
        batch_size=min(256, max(2, pcfg.eval_windows)),
        seed=cfg.seed + 5,
        device=device,
        progress=progress,
    )
    report = {
        "checkpoint": str(final),
        "held_out": val_src is not train_src,
        "train_seconds": time.perf_counter() - t0,
        "steps": run.total_steps,
        "metrics": metrics,
    }
    atomic_write_json(Path(out_dir) / "eval.json", report, indent=2)
    if progress:
        print(format_metrics(metrics))
    dist_ctx.barrier()
    return final
