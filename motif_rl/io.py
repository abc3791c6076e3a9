"""Atomic file output: a reader sees the old file or the new one, never half of one.

Every writer goes through a temporary sibling (same folder, so ``os.replace`` is atomic) that
is published only when complete and removed when the write fails::

    atomic_write_text(path, text)           atomic_write_json(path, obj, indent=2)
    with atomic_output(path) as tmp:        # any writer that wants a file name (h5py, savefig)
        fig.savefig(tmp)
    with atomic_directory(path) as tmp:     # a folder built whole, then swapped in
        (tmp / "model.safetensors").write_bytes(...)
    atomic_symlink(target, link)
    with folder_lock(path / ".lock", "stage X"):   # one writer at a time (the next one waits;
        ...                                        # wait=False: FolderLocked), pid/host inside
    output_folder(path, "--out")            # an --out that is a file: OutputPathError

Published files get the usual mode (0666 minus the umask; ``mkstemp`` alone gives 0600).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import socket
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def publish(tmp: str | os.PathLike, path: str | os.PathLike) -> None:
    """Give the finished temp file ``tmp`` the usual file mode and move it onto ``path``."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """A temp file name next to ``path``; published onto ``path`` when the block ends cleanly.

    suffix: the temp file's extension, for writers that infer the format from it (``.png``,
        ``.mp4``).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        publish(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (fsynced before it is published)."""
    with atomic_output(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(
    path: str | os.PathLike, obj: Any, *, indent: int | None = 2, newline: bool = True, **dumps
) -> Path:
    """Write ``json.dumps(obj, indent=indent, **dumps)`` (plus a final newline) to ``path``
    atomically."""
    return atomic_write_text(
        path, json.dumps(obj, indent=indent, **dumps) + ("\n" if newline else "")
    )


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike) -> Iterator[Path]:
    """An empty temp folder next to ``path``; swapped in for ``path`` (replacing it) when the block
    ends cleanly, removed when it fails."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if path.exists():
        old = path.parent / f".{path.name}.old-{os.getpid()}"
        os.replace(path, old)
        os.replace(tmp, path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, path)


def atomic_symlink(target: str | os.PathLike, link: str | os.PathLike) -> None:
    """Point ``link`` at ``target`` (relative or absolute, as given), replacing what is there."""
    link = Path(link)
    tmp = link.with_name(f".{link.name}.link-tmp-{os.getpid()}")
    with contextlib.suppress(FileNotFoundError):
        tmp.unlink()
    try:
        os.symlink(target, tmp)
        os.replace(tmp, link)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


class FolderLocked(RuntimeError):
    """Another live process holds the lock of an output folder (the message names it)."""


class OutputPathError(ValueError):
    """An output path that cannot be a folder (an existing file, for instance)."""


def output_folder(path: str | os.PathLike, option: str = "--out") -> Path:
    """``path`` as an output folder, created if missing; :class:`OutputPathError` if it exists
    and is not a folder."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(
            f"{option} {path} is an existing file, not a folder; give a folder path (it is "
            "created if missing)"
        )
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise OutputPathError(
            f"{option} {path}: a parent of it is a file, not a folder; give another path"
        ) from None
    return path


def _holder(fh) -> dict:
    """What the lock file says about its holder (``{}`` when empty or unreadable)."""
    try:
        fh.seek(0)
        data = json.loads(fh.read() or "{}")
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def _is_stale(holder: dict) -> bool:
    """True when the recorded holder ran on this host and is gone."""
    pid = holder.get("pid")
    return isinstance(pid, int) and holder.get("host") == socket.gethostname() and not _alive(pid)


def _describe(holder: dict) -> str:
    if not holder:
        return "another process"
    return (
        f"pid {holder.get('pid')} on {holder.get('host')} ({holder.get('what')}, since "
        f"{holder.get('since')})"
    )


@contextlib.contextmanager
def folder_lock(
    path: str | os.PathLike,
    what: str,
    prefix: str = "[run]",
    *,
    wait: bool = True,
    poll_s: float = 0.5,
) -> Iterator[None]:
    """Exclusive lock on the lock file ``path`` for the duration of the block.

    The holder's pid, host, ``what`` and start time are written into the file (and cleared on
    release). A second process waits for it, saying so (``<prefix> waiting for <what>: <path> is
    held by pid N on HOST ...``), or with ``wait=False`` gets :class:`FolderLocked` naming the
    holder. A lock whose recorded holder ran on this host and is gone (killed: its record is
    still in the file, or an orphaned child still has the file open) is taken over with a
    message. The kernel drops an ``flock`` when its process dies, so a plain ``kill -9`` never
    blocks the next run.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    announced = False
    while True:
        with open(path, "a+") as fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(fh)
                if _is_stale(holder):
                    print(
                        f"{prefix} taking over the lock {path}: its holder {_describe(holder)} "
                        "is gone",
                        flush=True,
                    )
                    with contextlib.suppress(FileNotFoundError):
                        if os.stat(path).st_ino == os.fstat(fh.fileno()).st_ino:
                            path.unlink()  # a fresh lock file; the orphan keeps the old inode
                    continue
                if not wait:
                    raise FolderLocked(
                        f"{path.parent} is in use: {_describe(holder)} holds {path}; wait for it "
                        "to finish or choose another folder"
                    ) from None
                if not announced:
                    print(
                        f"{prefix} waiting for {what}: {path} is held by {_describe(holder)}",
                        flush=True,
                    )
                    announced = True
                time.sleep(poll_s)
                continue
            try:
                same = os.stat(path).st_ino == os.fstat(fh.fileno()).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # taken over and replaced while we waited: lock the new file
                continue
            old = _holder(fh)
            if old and old.get("pid") != os.getpid():
                print(
                    f"{prefix} taking over the lock {path} left by {_describe(old)} (it did not "
                    "finish)",
                    flush=True,
                )
            record = {
                "pid": os.getpid(),
                "host": socket.gethostname(),
                "what": what,
                "since": time.strftime("%Y-%m-%dT%H:%M:%S"),
            }
            fh.seek(0)
            fh.truncate()
            fh.write(json.dumps(record))
            fh.flush()
            try:
                yield
            finally:
                fh.seek(0)
                fh.truncate()
                fh.flush()
                fcntl.flock(fh, fcntl.LOCK_UN)
            return
