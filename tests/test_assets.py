from pathlib import Path

import pytest

from motif_rl.assets import AssetError, ensure_robot_assets, require_robot_assets
from motif_rl.embodiment import get_embodiment


def _fake_source(root: Path) -> Path:
    for robot, urdf in (("xarm6", "xarm6_robotiq.urdf"), ("widowxai", "wxai_base.urdf")):
        d = root / "robots" / robot / "meshes"
        d.mkdir(parents=True)
        (d.parent / urdf).write_text("<robot/>")
        (d / "link.stl").write_bytes(b"solid")
        (d / "link.stl").chmod(0o444)  # sources are read-only in CI
    return root


@pytest.fixture
def asset_dir(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("MS_ASSET_DIR", str(tmp_path / "ms"))
    monkeypatch.delenv("MOTIF_ASSET_SOURCE", raising=False)
    return tmp_path / "ms" / "data"


def test_copies_from_local_source_then_is_idempotent(tmp_path, asset_dir):
    source = _fake_source(tmp_path / "src")
    assert ensure_robot_assets(source=source) == {
        "panda": "bundled",
        "xarm6": "copied",
        "widowxai": "copied",
    }
    copied = asset_dir / "robots" / "widowxai" / "meshes" / "link.stl"
    assert copied.read_bytes() == b"solid"
    copied.write_bytes(b"writable")  # the copy is the project's own, writable
    assert ensure_robot_assets(source=source) == {
        "panda": "bundled",
        "xarm6": "present",
        "widowxai": "present",
    }
    assert not list((asset_dir / "robots").glob(".*"))  # no temp dirs left behind


def test_source_from_environment_variable(tmp_path, asset_dir, monkeypatch):
    monkeypatch.setenv("MOTIF_ASSET_SOURCE", str(_fake_source(tmp_path / "src")))
    assert ensure_robot_assets(["xarm6"]) == {"xarm6": "copied"}


def test_source_missing_a_robot_names_it(tmp_path, asset_dir):
    source = _fake_source(tmp_path / "src")
    (source / "robots" / "widowxai" / "wxai_base.urdf").unlink()
    with pytest.raises(AssetError, match="'widowxai'.*robots/widowxai"):
        ensure_robot_assets(["widowxai"], source=source)


def test_download_error_message_from_maniskill_failure(asset_dir, monkeypatch):
    from mani_skill.utils import download_asset

    def fail(*args, **kwargs):
        raise OSError("Network is unreachable")

    monkeypatch.setattr(download_asset, "download", fail)
    with pytest.raises(AssetError) as info:
        ensure_robot_assets(["widowxai"])
    message = str(info.value)
    assert "widowxai" in message and "MOTIF_ASSET_SOURCE" in message and "internet" in message


def test_unwritable_asset_dir_is_a_clear_error(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("MS_ASSET_DIR", str(blocker / "ms"))  # a folder below a file cannot exist
    with pytest.raises(AssetError, match="not writable"):
        ensure_robot_assets(["xarm6"], source=_fake_source(tmp_path / "src"))


def test_require_names_robot_and_fixes(asset_dir):
    require_robot_assets(get_embodiment("panda"))  # bundled with ManiSkill
    with pytest.raises(AssetError, match="'xarm6'.*motif-rl assets"):
        require_robot_assets(get_embodiment("xarm6"))
