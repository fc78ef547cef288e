"""Temporary folders and files that name their owner, and the removal of those whose
owners are gone.

A process killed with SIGKILL (or by the kernel's OOM killer) runs no cleanup: the
FMU build's staging folder, the master's extracted FMUs, a sweep's folder or a
half-written ``.fmu`` stay behind.  So each is named ``<prefix><pid>-<random>`` (the
pid of the process that made it), and every process using a folder holds a shared
``flock`` on it while it does: its maker (:class:`Folder`) and any other process that
joins it (:meth:`Folder.join`, a sweep's workers).  The kernel releases a process's
locks however it ends.  Before a process makes one, it removes those of the same prefix
whose owners have ended (:func:`remove_stale`): the pid in the name is not running *and*
nobody holds the lock (the lock covers the processes that joined, and a pid of another
PID namespace sharing the folder; a reused pid only delays the removal).

Entries of the prefix without a pid in their name were made by earlier versions: one
holding a ``.owner.lock`` file is removed once nobody holds that file's lock, one
without it once :data:`OLD_STYLE_AGE_S` old.  Only entries of the current user are
touched.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

#: an entry of an earlier version (no pid in its name, no lock file) this old (s) is a
#: leftover
OLD_STYLE_AGE_S = 24 * 3600.0
_OLD_LOCK = ".owner.lock"   # the lock file of an earlier version's sweep folder
_PID = re.compile(r"(\d+)-")

_SWEPT: set = set()     # (folder, prefix) pairs this process has already cleaned


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:     # another user's process
        return True
    return True


def _take(path: str) -> int | None:
    """An fd of ``path`` (a file or a folder) holding its flock exclusively, or None if
    some process holds it."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def _remove(path: str) -> None:
    if os.path.isdir(path) and not os.path.islink(path):
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            os.unlink(path)


def remove_stale(prefix: str, folder: str | os.PathLike | None = None) -> list[str]:
    """Remove the entries ``<prefix>*`` of ``folder`` (default: the temporary folder)
    whose owners have ended; returns their paths."""
    folder = str(folder or tempfile.gettempdir())
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    me, uid, now = os.getpid(), os.getuid(), time.time()
    for entry in entries:
        if not entry.name.startswith(prefix):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if st.st_uid != uid or entry.is_symlink():
            continue
        m = _PID.match(entry.name, len(prefix))
        old_lock = os.path.join(entry.path, _OLD_LOCK)
        if m:
            pid = int(m.group(1))
            if pid == me or _running(pid):
                continue
            fd = _take(entry.path)
        elif entry.is_dir(follow_symlinks=False) and os.path.exists(old_lock):
            fd = _take(old_lock)
        elif now - st.st_mtime > OLD_STYLE_AGE_S:
            fd = _take(entry.path)
        else:
            continue
        if fd is None:
            continue
        try:        # held while removing: a process joining now finds it gone
            _remove(entry.path)
        finally:
            os.close(fd)
        removed.append(entry.path)
    return removed


def _sweep_once(prefix: str, folder) -> None:
    key = (str(folder or tempfile.gettempdir()), prefix)
    if key not in _SWEPT:
        _SWEPT.add(key)
        remove_stale(prefix, folder)


def _hold(path: str) -> int | None:
    """An fd of the folder ``path`` holding its flock shared, or None if it is gone."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return None
    fcntl.flock(fd, fcntl.LOCK_SH)   # waits while a remover holds it
    try:
        now, held = os.stat(path), os.fstat(fd)
        if (now.st_dev, now.st_ino) == (held.st_dev, held.st_ino):
            return fd
    except OSError:
        pass
    os.close(fd)                     # removed while we waited
    return None


class Folder:
    """A temporary folder ``<prefix><pid>-<random>`` held (shared flock) by this process
    until :meth:`remove` or :meth:`leave`; stale folders of the same prefix are removed
    first (once per process).  Other processes share it through :meth:`join`."""

    def __init__(self, prefix: str, folder: str | os.PathLike | None = None):
        _sweep_once(prefix, folder)
        self.path = tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}-",
                                     dir=None if folder is None else str(folder))
        self._fd = _hold(self.path)   # kept meanwhile: our pid is running

    @classmethod
    def join(cls, path: str | os.PathLike) -> Folder | None:
        """This process's hold on ``path``, a folder made by another process, or None
        if it is gone (its owners ended and removed it)."""
        fd = _hold(str(path))
        if fd is None:
            return None
        self = cls.__new__(cls)
        self.path, self._fd = str(path), fd
        return self

    def __fspath__(self) -> str:
        return self.path

    def remove(self) -> None:
        """Remove the folder (whoever else holds it) and give up the hold."""
        if self._fd is not None:
            shutil.rmtree(self.path, ignore_errors=True)
            os.close(self._fd)
            self._fd = None

    def leave(self) -> bool:
        """Give up the hold, and remove the folder if no other process holds it;
        returns whether it was removed."""
        if self._fd is None:
            return False
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self._fd)
            self._fd = None
            return False
        self.remove()
        return True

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
