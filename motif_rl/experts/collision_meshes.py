"""Convex collision meshes that mplib needs next to a robot's STL files.

mplib 0.1.1 loads each URDF collision mesh ``<mesh>`` as ``<mesh>.convex.stl`` (it
builds convex FCL shapes). The WidowX AI archive ships without them, so they are made
here, on demand, from the STL itself: a convex hull, made watertight by rounding and
merging vertices (trimesh's hull of ``link_3.stl`` has duplicate vertices otherwise).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from motif_rl.io import atomic_write_bytes

CONVEX_SUFFIX = ".convex.stl"


def collision_mesh_paths(urdf_path: str | os.PathLike) -> list[Path]:
    """Mesh files named by the ``<collision>`` elements of a URDF (resolved, unique, in order)."""
    urdf_path = Path(urdf_path)
    paths: list[Path] = []
    for collision in ET.parse(urdf_path).getroot().iter("collision"):
        for mesh in collision.iter("mesh"):
            filename = mesh.get("filename", "").removeprefix("package://")
            path = (urdf_path.parent / filename).resolve()
            if path not in paths:
                paths.append(path)
    return paths


def watertight_convex_hull(mesh_path: Path, decimals: int = 5):
    """Convex hull of a mesh file as a watertight ``trimesh.Trimesh``."""
    import numpy as np
    import trimesh

    mesh = trimesh.load(mesh_path, force="mesh", process=False)
    points = np.unique(np.round(np.asarray(mesh.vertices, dtype=np.float64), decimals), axis=0)
    hull = trimesh.convex.convex_hull(points)
    hull.merge_vertices()
    hull.remove_unreferenced_vertices()
    if not hull.is_watertight:
        hull = trimesh.convex.convex_hull(np.round(hull.vertices, decimals - 1))
    if not hull.is_watertight:
        raise RuntimeError(f"could not build a watertight convex hull of {mesh_path}")
    return hull


def ensure_convex_collision_meshes(urdf_path: str | os.PathLike) -> list[Path]:
    """Write ``<mesh>.convex.stl`` for every collision mesh of the URDF that lacks one.

    Idempotent (existing files are kept) and atomic (each file is written to a temp name
    in the same folder, then renamed). Returns the files it wrote.
    """
    written: list[Path] = []
    for mesh_path in collision_mesh_paths(urdf_path):
        target = mesh_path.with_name(mesh_path.name + CONVEX_SUFFIX)
        if target.exists():
            continue
        if not mesh_path.exists():
            raise FileNotFoundError(
                f"{urdf_path} names collision mesh {mesh_path}, which does not exist"
            )
        if not os.access(mesh_path.parent, os.W_OK):
            raise PermissionError(
                f"mplib needs {target}, but {mesh_path.parent} is not writable; point MS_ASSET_DIR "
                "at a writable copy of the robot assets (`motif-rl assets`)"
            )
        hull = watertight_convex_hull(mesh_path)
        atomic_write_bytes(target, hull.export(file_type="stl"))
        written.append(target)
    return written
