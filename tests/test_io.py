"""Atomic output (motif_rl.io): whole files or nothing, the usual mode, folders swapped whole."""

import json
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


def _holder_process(lock, seconds: float, record: str | None = None):
    """A separate process holding ``lock`` (optionally writing ``record`` as its holder)."""
    import subprocess
    import sys

    code = (
        "import fcntl, sys, time\n"
        f"fh = open({str(lock)!r}, 'a+'); fcntl.flock(fh, fcntl.LOCK_EX)\n"
        + (
            f"fh.seek(0); fh.truncate(); fh.write({record!r}); fh.flush()\n"
            if record is not None
            else "import os, json, socket; fh.write(json.dumps({'pid': os.getpid(), "
            "'host': socket.gethostname(), 'what': 'holder', 'since': 'now'})); fh.flush()\n"
        )
        + f"print('held', flush=True); time.sleep({seconds})\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def _dead_pid() -> int:
    import subprocess

    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_a_second_process_is_refused_with_the_holders_pid_and_host(tmp_path):
    import socket

    from motif_rl.io import FolderLocked

    holder = _holder_process(tmp_path / ".lock", 30)
    try:
        with (
            pytest.raises(FolderLocked, match=f"pid {holder.pid} on {socket.gethostname()}"),
            folder_lock(tmp_path / ".lock", "test", wait=False),
        ):
            pass
    finally:
        holder.kill()
        holder.wait()


def test_a_second_process_waits_with_a_message_then_gets_the_lock(tmp_path, capsys):
    holder = _holder_process(tmp_path / ".lock", 1.0)
    t0 = time.monotonic()
    with folder_lock(tmp_path / ".lock", "stage X", prefix="[t]", poll_s=0.1):
        waited = time.monotonic() - t0
        record = json.loads((tmp_path / ".lock").read_text())
    holder.wait()
    assert waited > 0.3 and record["pid"] == os.getpid()
    assert f"[t] waiting for stage X: {tmp_path / '.lock'} is held by pid {holder.pid}" in (
        capsys.readouterr().out
    )
    assert (tmp_path / ".lock").read_text() == ""  # cleared on release


def test_the_record_of_a_killed_holder_is_taken_over_with_a_message(tmp_path, capsys):
    import socket

    dead = _dead_pid()
    (tmp_path / ".lock").write_text(
        json.dumps({"pid": dead, "host": socket.gethostname(), "what": "x", "since": "t"})
    )
    with folder_lock(tmp_path / ".lock", "test"):
        pass
    assert f"taking over the lock {tmp_path / '.lock'} left by pid {dead}" in (
        capsys.readouterr().out
    )


def test_a_lock_held_by_an_orphan_of_a_dead_holder_is_taken_over(tmp_path, capsys):
    """The recorded holder is gone but its file is still locked (an orphaned child inherited
    it): the lock file is replaced and the new run goes on, saying so."""
    import socket

    dead = _dead_pid()
    record = json.dumps({"pid": dead, "host": socket.gethostname(), "what": "x", "since": "t"})
    orphan = _holder_process(tmp_path / ".lock", 30, record=record)
    try:
        with folder_lock(tmp_path / ".lock", "test", wait=False):
            assert json.loads((tmp_path / ".lock").read_text())["pid"] == os.getpid()
    finally:
        orphan.kill()
        orphan.wait()
    assert f"its holder pid {dead}" in capsys.readouterr().out


def test_output_folder_refuses_an_existing_file(tmp_path):
    from motif_rl.io import OutputPathError, output_folder

    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputPathError, match="--out .* is an existing file"):
        output_folder(tmp_path / "f")
    assert output_folder(tmp_path / "new" / "dir").is_dir()
