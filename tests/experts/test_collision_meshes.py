"""Convex collision meshes for mplib: watertight, idempotent, atomic (no simulator)."""

import trimesh

from motif_rl.experts.collision_meshes import collision_mesh_paths, ensure_convex_collision_meshes

URDF = """<robot name="r">
  <link name="a"><collision><geometry><mesh filename="meshes/a.stl"/></geometry></collision>
    <visual><geometry><mesh filename="meshes/visual_only.stl"/></geometry></visual></link>
  <link name="b"><collision><geometry><mesh filename="package://meshes/b.stl"/></geometry></collision></link>
</robot>"""


def _robot(tmp_path):
    (tmp_path / "meshes").mkdir()
    # A mesh with duplicated, slightly perturbed vertices: its raw hull is not watertight.
    box = trimesh.creation.box((0.1, 0.05, 0.02))
    noisy = trimesh.Trimesh(
        vertices=list(box.vertices) + list(box.vertices + 1e-7), faces=box.faces, process=False
    )
    noisy.export(tmp_path / "meshes" / "a.stl")
    trimesh.creation.icosphere(radius=0.03).export(tmp_path / "meshes" / "b.stl")
    urdf = tmp_path / "r.urdf"
    urdf.write_text(URDF)
    return urdf


def test_only_collision_meshes_are_listed(tmp_path):
    urdf = _robot(tmp_path)
    assert [p.name for p in collision_mesh_paths(urdf)] == ["a.stl", "b.stl"]


def test_convex_meshes_are_watertight_idempotent_and_atomic(tmp_path):
    urdf = _robot(tmp_path)
    written = ensure_convex_collision_meshes(urdf)
    assert sorted(p.name for p in written) == ["a.stl.convex.stl", "b.stl.convex.stl"]
    for p in written:
        hull = trimesh.load(p)
        assert hull.is_watertight and hull.is_convex
    a = trimesh.load(tmp_path / "meshes" / "a.stl.convex.stl")
    assert abs(a.volume - 0.1 * 0.05 * 0.02) < 1e-6
    before = {p: p.stat().st_mtime_ns for p in written}
    assert ensure_convex_collision_meshes(urdf) == []  # nothing to do the second time
    assert {p: p.stat().st_mtime_ns for p in written} == before
    assert not list((tmp_path / "meshes").glob(".*tmp"))  # no temp files left behind
