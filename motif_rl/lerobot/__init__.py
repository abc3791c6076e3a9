"""LeRobot datasets in and out: ``motif-rl data export-lerobot`` / ``import-lerobot``.

LeRobot's on-disk format v3.0 is written and read with pyarrow + imageio (the ``lerobot`` package
is not a dependency); :mod:`motif_rl.lerobot.schema` holds the layout and the key mapping.
"""
