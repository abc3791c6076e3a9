"""motif-rl: MOTIF (action motifs for few-shot cross-embodiment transfer) on ManiSkill 3."""

from motif_rl.paths import configure_maniskill_asset_dir

configure_maniskill_asset_dir()

__version__ = "0.1.0"
