"""Atomic output (motif_rl.io): whole files or nothing, the usual mode, folders swapped whole."""

import os
import stat
import threading
import time

import pytest

from motif_rl.io import (
    atomic_directory,
    atomic_output,
    atomic_symlink,
    atomic_write_json,
    atomic_write_text,
    folder_lock,
)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_written_files_get_the_usual_mode_not_mkstemps_0600(tmp_path):
    old = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "a" / "x.txt", "hello")
    finally:
        os.umask(old)
    assert path.read_text() == "hello" and _mode(path) == 0o644


def test_json_keeps_the_callers_layout(tmp_path):
    atomic_write_json(tmp_path / "a.json", {"b": 1, "a": [1, 2]}, indent=1, newline=False)
    assert (tmp_path / "a.json").read_text() == '{\n "b": 1,\n "a": [\n  1,\n  2\n ]\n}'


def test_a_failed_write_leaves_the_old_file_and_no_temp(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError), atomic_output(path, suffix=".png") as tmp:
        assert tmp.suffix == ".png"
        tmp.write_text("half")
        raise RuntimeError("writer died")
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["x.txt"]


def test_a_directory_is_swapped_in_whole_or_not_at_all(tmp_path):
    target = tmp_path / "ckpt"
    with atomic_directory(target) as tmp:
        (tmp / "a").write_text("1")
    with pytest.raises(ValueError), atomic_directory(target) as tmp:
        (tmp / "b").write_text("2")
        raise ValueError
    assert sorted(os.listdir(target)) == ["a"] and sorted(os.listdir(tmp_path)) == ["ckpt"]
    with atomic_directory(target) as tmp:
        (tmp / "c").write_text("3")
    assert sorted(os.listdir(target)) == ["c"]


def test_symlink_is_replaced_atomically(tmp_path):
    (tmp_path / "one").mkdir()
    (tmp_path / "two").mkdir()
    atomic_symlink("one", tmp_path / "link")
    atomic_symlink("two", tmp_path / "link")
    assert os.readlink(tmp_path / "link") == "two" and len(os.listdir(tmp_path)) == 3


def test_folder_lock_is_exclusive(tmp_path):
    seen = []
    with folder_lock(tmp_path / "x.lock", "test"):
        t = threading.Thread(
            target=lambda: seen.append(folder_lock(tmp_path / "x.lock", "test").__enter__())
        )
        t.start()
        time.sleep(0.2)
        assert seen == []  # still waiting
    t.join(5)
    assert len(seen) == 1
