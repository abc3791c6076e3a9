"""The tiny synthetic data every Stage I -> II -> III test pipeline trains on, in private
cache/home folders (restored afterwards)."""

import contextlib
import os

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
