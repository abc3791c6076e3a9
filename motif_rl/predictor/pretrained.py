"""Load a trained Stage II predictor (Stage III freezes it).

A predictor checkpoint is self-contained except for large pretrained vision backbones:
it holds the trained context weights, the cached instruction table, the resampler and a
copy of the frozen Stage I tokenizer. DINOv2 weights are re-loaded from
``predictor.encoders.vision_weights`` (or ``vision_weights=``) and must hash to the value
recorded in the manifest (``encoders.parts.vision.params_sha256``); a missing folder or other
weights are refused naming the recorded source and the override.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from motif_rl.checkpoint import CheckpointError, load_checkpoint, load_state_checked
from motif_rl.config import TokenizerModelConfig
from motif_rl.config.overrides import from_dict
from motif_rl.config.predictor import PredictorStageConfig
from motif_rl.encoders.factory import build_context_encoder
from motif_rl.encoders.frozen import WeightsFolderError
from motif_rl.predictor.model import MotifPredictor

LANGUAGE_PREFIX = "parts.language."
VISION_WEIGHTS_KEY = "predictor.encoders.vision_weights"


def load_predictor(path: str | Path, vision_weights: str | None = None, vision_model=None):
    """(context encoder, predictor, tokenizer, checkpoint), all in eval mode.

    Use ``motif_rl.predictor.modules.make_motif_inference(context, predictor, tokenizer)`` for
    the TensorDict chain observation -> MOTIF_PRED -> MOTIF_Z_Q / MOTIF_CODES.
    """
    from motif_rl.tokenizer.model import MotifTokenizer

    ckpt = load_checkpoint(path)
    if ckpt.manifest.get("stage") != "predictor" or "predictor" not in ckpt.config:
        raise CheckpointError(
            f"{ckpt.path} is a {ckpt.manifest.get('stage')!r} checkpoint, not a predictor "
            "checkpoint"
        )
    pcfg = from_dict(PredictorStageConfig, ckpt.config["predictor"], prefix="predictor.")
    if vision_weights is not None:
        pcfg = replace(pcfg, encoders=replace(pcfg.encoders, vision_weights=vision_weights))
    tcfg = from_dict(
        TokenizerModelConfig, ckpt.config["tokenizer"]["model"], prefix="tokenizer.model."
    )
    tokenizer = MotifTokenizer(tcfg, ckpt.config["data"]["window_size"])
    load_state_checked(tokenizer, ckpt.submodule_state("tokenizer"), "tokenizer", ckpt.path)
    tokenizer.requires_grad_(False).eval()

    context_state = ckpt.submodule_state("context")
    kwargs = {}
    parts = ckpt.manifest["encoders"]["parts"]
    if "language" in parts:
        ident = parts["language"]
        texts = {int(i): t for i, t in ident["instructions"].items()}
        kwargs["texts"] = texts
        kwargs["language_cache"] = (
            context_state[LANGUAGE_PREFIX + "table"],
            context_state[LANGUAGE_PREFIX + "table_mask"],
            ident,
        )
    if vision_model is not None:
        kwargs["vision_model"] = vision_model
    vision = parts.get("vision", {})
    recorded = (
        f"sha256 {vision['params_sha256'][:12]}... of {vision.get('source')!r}"
        if vision.get("params_sha256")
        else ""
    )
    try:
        context = build_context_encoder(pcfg.encoders, **kwargs)
    except WeightsFolderError as err:
        raise WeightsFolderError(
            f"{ckpt.path} needs the frozen DINOv2 weights it was trained with ({recorded}): put "
            f"them back, or pass {VISION_WEIGHTS_KEY}=DIR (vision_weights= in load_predictor) for "
            f"a moved folder. {err}"
        ) from None
    context.load_checkpoint_state(context_state, str(ckpt.path))
    if vision.get("params_sha256"):
        now = context.parts["vision"].image_encoder.identity()["params_sha256"]
        if now != vision["params_sha256"]:
            raise CheckpointError(
                f"the vision weights loaded from {pcfg.encoders.vision_weights!r} are not the ones "
                f"{ckpt.path} was trained with (sha256 {now[:12]}... here, {recorded} in its "
                f"manifest): point {VISION_WEIGHTS_KEY} (vision_weights= in load_predictor) at "
                "the original weights, or train Stage II again with these"
            )
    predictor = MotifPredictor(pcfg.model, pcfg.encoders.context_dim, tcfg.latent_dim)
    load_state_checked(predictor, ckpt.submodule_state("predictor"), "predictor", ckpt.path)
    return context.eval(), predictor.eval(), tokenizer, ckpt
