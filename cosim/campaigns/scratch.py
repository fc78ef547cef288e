"""A sweep's temporary folders (the FMUs extracted for its workers), removed when their
owners are gone, also when they were killed.

A folder holds a lock file, ``.owner.lock``, that every process using the folder holds
with a shared ``flock``.  The kernel releases the locks of a process however it ends, so
once nobody holds the lock it can be taken exclusively: the folder is left over (its
sweep was killed with SIGKILL, say) and the next sweep removes it
(:func:`remove_stale`).  Folders of this prefix without a lock file, as versions before
the lock file made them, are removed once a day old.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import tempfile
import time
from pathlib import Path

PREFIX = "rendezvous-sweep-"
LOCK = ".owner.lock"
#: a folder of PREFIX without LOCK this old (s) is a leftover of an earlier version
UNLOCKED_AGE_S = 24 * 3600.0


def make(prefix: str = PREFIX):
    """A new temporary folder and this process's hold on it: ``(path, lock file)``;
    the folder is the process's until the lock file is closed."""
    root = Path(tempfile.mkdtemp(prefix=prefix))
    new = root / (LOCK + ".new")    # not taken for a lock file before it is held
    fh = open(new, "w")
    fcntl.flock(fh, fcntl.LOCK_SH)
    os.rename(new, root / LOCK)
    return root, fh


def hold(root: Path):
    """A shared hold on ``root`` (made by :func:`make` in another process), or None
    if the folder is gone (its owner ended and removed it)."""
    try:
        fh = open(Path(root) / LOCK)
    except OSError:
        return None
    fcntl.flock(fh, fcntl.LOCK_SH)
    if not (Path(root) / LOCK).exists():   # removed while we waited for the lock
        fh.close()
        return None
    return fh


def remove_if_unowned(root: Path, fh=None) -> bool:
    """Remove ``root`` if no process but this one holds it (``fh``: this process's
    hold, which is given up either way)."""
    mine = fh is not None
    try:
        if not mine:
            fh = open(Path(root) / LOCK)
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        if fh is not None:
            fh.close()
        return False
    try:
        shutil.rmtree(root, ignore_errors=True)
    finally:
        fh.close()
    return True


def remove_stale(parent: Path | None = None, prefix: str = PREFIX) -> list[Path]:
    """Remove the folders ``prefix*`` in ``parent`` (the temporary folder) that no
    process holds any more; returns them."""
    removed = []
    now = time.time()
    for d in Path(parent or tempfile.gettempdir()).glob(prefix + "*"):
        try:
            st = d.lstat()
            if not d.is_dir() or d.is_symlink() or st.st_uid != os.getuid():
                continue
            if (d / LOCK).exists():
                gone = remove_if_unowned(d)
            elif now - st.st_mtime > UNLOCKED_AGE_S:
                shutil.rmtree(d, ignore_errors=True)
                gone = True
            else:
                gone = False
        except OSError:
            continue
        if gone:
            removed.append(d)
    return removed
