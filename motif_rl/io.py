"""Atomic file output: a reader sees the old file or the new one, never half of one.

Every writer goes through a temporary sibling (same folder, so ``os.replace`` is atomic) that
is published only when complete and removed when the write fails::

    atomic_write_text(path, text)           atomic_write_json(path, obj, indent=2)
    with atomic_output(path) as tmp:        # any writer that wants a file name (h5py, savefig)
        fig.savefig(tmp)
    with atomic_directory(path) as tmp:     # a folder built whole, then swapped in
        (tmp / "model.safetensors").write_bytes(...)
    atomic_symlink(target, link)
    with folder_lock(path / ".lock", "stage X"):   # one writer at a time (the next one waits)
        ...

Published files get the usual mode (0666 minus the umask; ``mkstemp`` alone gives 0600).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import tempfile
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


@contextlib.contextmanager
def folder_lock(path: str | os.PathLike, what: str, prefix: str = "[run]") -> Iterator[None]:
    """Exclusive lock on the lock file ``path`` for the duration of the block; a second process
    waits for it, saying so (``<prefix> waiting for <what>: another run holds <path>``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            print(f"{prefix} waiting for {what}: another run holds {path}", flush=True)
            fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
