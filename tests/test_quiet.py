"""motif_rl.quiet: the known third-party noise is dropped, nothing else."""

import logging


def test_the_filter_drops_only_the_known_message():
    from motif_rl.quiet import _DropKnownNoise

    f = _DropKnownNoise()
    rec = logging.LogRecord("mani_skill ", logging.WARNING, "", 0, "%s", ("x",), None)
    assert f.filter(rec)
    rec.args = ("No initial pose set for actor builder of goal_region",)
    assert not f.filter(rec)


def test_loading_demonstrations_logs_no_storage_info(tmp_path, caplog):
    from motif_rl.data.buffer import load_demonstrations
    from motif_rl.data.synthetic import write_synthetic_dataset

    d = write_synthetic_dataset(
        tmp_path / "d",
        robots=["panda"],
        tasks=["PushCube"],
        episodes_per_pair=2,
        min_steps=5,
        max_steps=8,
    )
    torchrl_logger = logging.getLogger("torchrl")
    seen = []
    handler = logging.Handler()
    handler.emit = lambda record: seen.append(record.getMessage())
    torchrl_logger.addHandler(handler)
    try:
        load_demonstrations(d, cache_root=tmp_path / "cache", progress=False)
    finally:
        torchrl_logger.removeHandler(handler)
    assert not [m for m in seen if "Initialized LazyMemmapStorage" in m]
