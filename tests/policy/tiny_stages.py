"""The tiny synthetic data every Stage I -> II -> III test pipeline trains on, in private
cache/home folders (restored afterwards)."""

import contextlib
import os

# tiny sizes of every stage, 2 training steps each (dotted overrides of the cpu preset)
TOKENIZER = [
    "tokenizer.model.d_model=16",
    "tokenizer.model.latent_dim=8",
    "tokenizer.model.encoder_layers=1",
    "tokenizer.model.decoder_layers=1",
    "tokenizer.model.num_heads=2",
    "tokenizer.model.codebook_size=16",
    "tokenizer.model.discriminator_hidden=16",
    "tokenizer.train.batch_size=8",
    "tokenizer.train.max_steps=2",
]
PREDICTOR = [
    "predictor.model.dim=16",
    "predictor.model.depth=1",
    "predictor.model.heads=2",
    "predictor.model.dim_head=8",
    "predictor.encoders.context_dim=16",
    "predictor.encoders.state_hidden=16",
    "predictor.encoders.fixed_dim=8",
    "predictor.train.batch_size=8",
    "predictor.train.max_steps=2",
    "predictor.eval_windows=16",
]
POLICY = [
    "policy.model.hidden_size=16",
    "policy.model.num_layers=1",
    "policy.model.num_heads=2",
    "policy.model.projector_hidden=16",
    "policy.model.time_frequency_dim=16",
    "policy.train.batch_size=8",
    "policy.train.max_steps=2",
    "policy.train.val_batches=1",
]

ALLOC = (
    "{panda: {PushCube: few, PickCube: full}, xarm6: {PushCube: full, PickCube: full}, "
    "widowxai: {PushCube: full, PickCube: few}}"
)


@contextlib.contextmanager
def private_motif_dirs(root):
    """MOTIF_DATA_CACHE / MOTIF_HOME point inside ``root`` meanwhile (restored afterwards)."""
    saved = {k: os.environ.get(k) for k in ("MOTIF_DATA_CACHE", "MOTIF_HOME")}
    os.environ["MOTIF_DATA_CACHE"], os.environ["MOTIF_HOME"] = (
        str(root / "cache"),
        str(root / "home"),
    )
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def tiny_stage_data(root):
    """Yield the ``data.*`` overrides of a 3 robots x 2 tasks x 4 episodes synthetic dataset
    under ``root``, with MOTIF_DATA_CACHE / MOTIF_HOME pointing inside ``root`` meanwhile."""
    from motif_rl.data.synthetic import write_synthetic_dataset

    with private_motif_dirs(root):
        syn = write_synthetic_dataset(
            root / "syn",
            tasks=["PushCube", "PickCube"],
            episodes_per_pair=4,
            min_steps=30,
            max_steps=40,
            seed=0,
        )
        yield [
            "data.source=demos",
            f"data.dataset_dir={syn}",
            f"data.allocation={ALLOC}",
            "data.shots=1",
            "data.full_demos=3",
            "data.val_fraction=0.25",
        ]
