"""Temporary folders and files that name their owner, and the removal of those whose
owner is gone.

A process killed with SIGKILL (or by the kernel's OOM killer) runs no cleanup: the
FMU build's staging folder, the master's extracted FMUs or a half-written ``.fmu``
stay behind.  So each is named ``<prefix><pid>-<random>`` (the pid of the process
that made it); a folder's owner also holds an exclusive ``flock`` on it while it is
in use.  Before a process makes one, it removes those of the same prefix whose owner
has ended: the pid is not running *and* nobody holds the lock (the lock covers a pid
of another PID namespace sharing the folder; a reused pid only delays the removal).
Only entries of the current user are touched.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import tempfile
from pathlib import Path

_SWEPT: set = set()     # (folder, prefix) pairs this process has already cleaned


def _owner(name: str, prefix: str) -> int | None:
    head = name[len(prefix):].split("-", 1)[0]
    return int(head) if head.isdigit() else None


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:     # another user's process
        return True
    return True


def _unlocked(path: str) -> bool:
    """Nobody holds the flock of ``path`` (a file or a folder)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def remove_stale(prefix: str, folder: str | os.PathLike | None = None) -> list[str]:
    """Remove the entries ``<prefix><pid>-*`` of ``folder`` (default: the temporary
    folder) whose process has ended; returns their paths."""
    folder = str(folder or tempfile.gettempdir())
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    me, uid = os.getpid(), os.getuid()
    for entry in entries:
        if not entry.name.startswith(prefix):
            continue
        pid = _owner(entry.name, prefix)
        if pid is None or pid == me:
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if st.st_uid != uid or entry.is_symlink() or _running(pid) or \
                not _unlocked(entry.path):
            continue
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
        removed.append(entry.path)
    return removed


def _sweep_once(prefix: str, folder) -> None:
    key = (str(folder or tempfile.gettempdir()), prefix)
    if key not in _SWEPT:
        _SWEPT.add(key)
        remove_stale(prefix, folder)


class Folder:
    """A temporary folder ``<prefix><pid>-<random>`` held (flock) until :meth:`remove`;
    stale folders of the same prefix are removed first (once per process)."""

    def __init__(self, prefix: str, folder: str | os.PathLike | None = None):
        _sweep_once(prefix, folder)
        self.path = tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}-",
                                     dir=None if folder is None else str(folder))
        self._fd = os.open(self.path, os.O_RDONLY)
        fcntl.flock(self._fd, fcntl.LOCK_EX)

    def __fspath__(self) -> str:
        return self.path

    def remove(self) -> None:
        if self._fd is not None:
            shutil.rmtree(self.path, ignore_errors=True)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> str:
        return self.path

    def __exit__(self, *exc) -> None:
        self.remove()


def partial_file(final: Path) -> Path:
    """A new, empty file ``.<name>.<pid>-<random>.partial`` beside ``final``, to be
    written and renamed onto it (two processes never share one); stale ones of
    ``final`` are removed first (once per process)."""
    final = Path(final)
    prefix = f".{final.name}."
    _sweep_once(prefix, final.parent)
    fd, tmp = tempfile.mkstemp(prefix=f"{prefix}{os.getpid()}-", suffix=".partial",
                               dir=final.parent)
    os.close(fd)
    return Path(tmp)
