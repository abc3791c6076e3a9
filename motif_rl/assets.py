"""Robot descriptions (URDF + meshes) in the project's writable ManiSkill asset dir.

Panda ships inside the ManiSkill wheel; xArm6 and WidowX AI are downloaded by
ManiSkill on first use. On machines without internet, ``MOTIF_ASSET_SOURCE=DIR``
names a folder laid out like ManiSkill's ``$MS_ASSET_DIR/data`` (``robots/xarm6``,
``robots/widowxai``); its robot folders are copied into the asset dir. The source is
never written to.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from motif_rl.embodiment import EmbodimentSpec, get_embodiment, list_embodiments
from motif_rl.io import atomic_directory
from motif_rl.paths import maniskill_asset_dir

ASSET_SOURCE_ENV = "MOTIF_ASSET_SOURCE"


class AssetError(RuntimeError):
    """A robot description is missing and could not be provisioned."""


def asset_data_dir() -> Path:
    """``$MS_ASSET_DIR/data``: where ManiSkill looks for downloaded assets."""
    return maniskill_asset_dir() / "data"


def robot_asset_path(spec: EmbodimentSpec) -> Path | None:
    """Folder holding the robot's description, or None when it ships with ManiSkill."""
    return asset_data_dir() / spec.asset_subdir if spec.asset_subdir else None


def robot_assets_present(spec: EmbodimentSpec) -> bool:
    path = robot_asset_path(spec)
    return path is None or (path.is_dir() and any(path.glob("*.urdf")))


def _check_writable(path: Path) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path):
            pass
    except OSError as err:
        raise AssetError(
            f"the ManiSkill asset dir {path} is not writable ({err.strerror}); set MS_ASSET_DIR "
            "to a writable folder (or MOTIF_HOME, whose 'maniskill' subfolder is the default)"
        ) from None


def _copy_from_source(spec: EmbodimentSpec, source: Path, target: Path) -> None:
    src = source / spec.asset_subdir
    if not (src.is_dir() and any(src.glob("*.urdf"))):
        raise AssetError(
            f"robot {spec.name!r}: {ASSET_SOURCE_ENV}={source} has no {spec.asset_subdir}/*.urdf; "
            f"point {ASSET_SOURCE_ENV} at a folder laid out like ManiSkill's asset dir "
            f"(robots/xarm6, robots/widowxai), or unset it to download with ManiSkill"
        )
    # Copied next to the target and swapped in whole: a killed copy never looks like a
    # complete asset.
    with atomic_directory(target) as tmp:
        shutil.copytree(src, tmp, dirs_exist_ok=True, copy_function=shutil.copy)
        for p in [tmp, *tmp.rglob("*")]:  # the source may be read-only; the copy must not be
            p.chmod(p.stat().st_mode | 0o200)


def _download(spec: EmbodimentSpec) -> None:
    from mani_skill.utils import assets, download_asset

    try:
        download_asset.download(
            assets.DATA_SOURCES[spec.asset_id], verbose=True, non_interactive=True
        )
    except Exception as err:  # urllib raises several types offline; all mean the same here
        raise AssetError(
            f"robot {spec.name!r}: its description is not in {robot_asset_path(spec)} and "
            f"ManiSkill could not download it ({type(err).__name__}: {err}). Fix: either set "
            f"{ASSET_SOURCE_ENV}=DIR to a local copy laid out like ManiSkill's asset dir "
            f"(e.g. ../shared/maniskill-assets) and run `motif-rl assets`, or connect to the "
            f"internet and run `motif-rl assets` so ManiSkill downloads '{spec.asset_id}'"
        ) from None
    if not robot_assets_present(spec):
        raise AssetError(
            f"robot {spec.name!r}: download finished but {robot_asset_path(spec)} has no URDF"
        )


def ensure_robot_assets(
    robots: Iterable[str] | None = None, source: str | os.PathLike | None = None
) -> dict[str, str]:
    """Make sure each robot's description is in the asset dir.

    Returns ``{robot: how}`` with ``how`` one of "bundled", "present", "copied", "downloaded".
    ``source`` defaults to ``$MOTIF_ASSET_SOURCE``.
    """
    names = list(robots) if robots is not None else list_embodiments()
    specs = [get_embodiment(n) for n in names]
    if source is None and os.environ.get(ASSET_SOURCE_ENV):
        source = os.environ[ASSET_SOURCE_ENV]
    source_path = Path(source).expanduser().resolve() if source else None
    if source_path is not None and not source_path.is_dir():
        raise AssetError(f"{ASSET_SOURCE_ENV}={source} is not a directory")
    report: dict[str, str] = {}
    for spec in specs:
        target = robot_asset_path(spec)
        if target is None:
            report[spec.name] = "bundled"
            continue
        if robot_assets_present(spec):
            report[spec.name] = "present"
            continue
        _check_writable(target.parent)
        if source_path is not None:
            _copy_from_source(spec, source_path, target)
            report[spec.name] = "copied"
        else:
            _download(spec)
            report[spec.name] = "downloaded"
    return report


def require_robot_assets(spec: EmbodimentSpec) -> None:
    """Raise a clear :class:`AssetError` if the robot's description is missing."""
    if not robot_assets_present(spec):
        raise AssetError(
            f"robot {spec.name!r}: its description is missing from {robot_asset_path(spec)}. "
            f"Fix: run `motif-rl assets` (or `make setup`) with {ASSET_SOURCE_ENV}=DIR naming a "
            f"local copy (e.g. ../shared/maniskill-assets), or with internet access so ManiSkill "
            f"downloads '{spec.asset_id}'"
        )
