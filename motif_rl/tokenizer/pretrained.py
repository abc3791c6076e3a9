"""Load a trained tokenizer from a checkpoint directory (Stages II/III freeze it)."""

from __future__ import annotations

from pathlib import Path

from motif_rl.checkpoint import (
    Checkpoint,
    CheckpointError,
    check_config_matches,
    load_checkpoint,
    load_state_checked,
)
from motif_rl.config import TokenizerModelConfig
from motif_rl.config.overrides import from_dict, to_dict
from motif_rl.tokenizer.discriminator import EmbodimentDiscriminator
from motif_rl.tokenizer.model import MotifTokenizer


def load_tokenizer(
    path: str | Path,
    expected: TokenizerModelConfig | None = None,
    window_size: int | None = None,
    with_discriminator: bool = False,
) -> tuple[MotifTokenizer, EmbodimentDiscriminator | None, Checkpoint]:
    """Rebuild the tokenizer a checkpoint was trained with and load its weights (eval mode).

    ``expected`` / ``window_size``: what the caller's recipe says; a checkpoint trained with
    other sizes (e.g. another preset) is rejected with the list of differing fields. The
    discriminator (``with_discriminator``) carries ``robots``: its classes by name.
    """
    ckpt = load_checkpoint(path)
    try:
        # checkpoints from before the gripper channel existed have none
        saved_model = {"gripper_channel": False, **ckpt.config["tokenizer"]["model"]}
        saved_window = ckpt.config["data"]["window_size"]
    except (KeyError, TypeError):
        raise CheckpointError(
            f"{ckpt.path} is not a tokenizer checkpoint "
            "(its config.json has no tokenizer.model / data.window_size)"
        ) from None
    if ckpt.manifest.get("stage") not in (None, "tokenizer"):
        raise CheckpointError(
            f"{ckpt.path} is a {ckpt.manifest.get('stage')!r} checkpoint, "
            "not a tokenizer checkpoint"
        )
    if expected is not None:
        want = to_dict(expected)
        if want.get("num_embodiments") == 0:  # "derived from the data": whatever it was
            want["num_embodiments"] = saved_model.get("num_embodiments", 0)
        check_config_matches(saved_model, want, "tokenizer.model", ckpt.path)
    if window_size is not None and window_size != saved_window:
        raise CheckpointError(
            f"checkpoint {ckpt.path} was trained on windows of {saved_window} steps, "
            f"this recipe uses data.window_size={window_size}"
        )
    cfg = from_dict(TokenizerModelConfig, saved_model, prefix="tokenizer.model.")
    tokenizer = MotifTokenizer(cfg, saved_window)
    load_state_checked(tokenizer, ckpt.submodule_state("tokenizer"), "tokenizer", ckpt.path)
    tokenizer.eval()
    disc = None
    if with_discriminator:
        state = ckpt.submodule_state("discriminator")
        if state:
            disc = EmbodimentDiscriminator.from_config(cfg)
            load_state_checked(disc, state, "discriminator", ckpt.path)
            disc.eval()
            # class i = robots[i] (older checkpoints: the first robots of their robot table)
            disc.robots = list(
                ckpt.manifest.get("discriminator_robots") or ckpt.robot_table[: disc.num_classes]
            )
    return tokenizer, disc, ckpt
