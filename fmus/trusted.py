"""Compiled code is used only when it is this user's own: private folders, verified files.

The FMU binaries ``rendezvous build`` ships and the master's step loop a run loads are
compiled into folders that no other user can write, and used only after
:func:`verified` has found them whole:

* :func:`private_folder` makes a folder with mode 0700 and, whether it made it or
  found it, checks it before use: a folder, not a symbolic link, owned by this user,
  in a parent that no other user can rename it out of (writable by all, then only if
  sticky).  A folder of this user's that others could write is closed (mode 0700).
  Anything else is :class:`UnsafeFolder`, saying why and what to do.
* Beside each library, ``<name>.sha256`` records the SHA-256 of the file as it was
  compiled (the format of ``sha256sum``).  :func:`verified` holds both to being regular
  files of this user's that no one else can write, and the library to its record: a
  truncated, zeroed or replaced library, or one without a record, is compiled again and
  never mapped.
"""

from __future__ import annotations

import hashlib
import os
import stat
from pathlib import Path

#: the suffix of a library's record of its SHA-256
RECORD_SUFFIX = ".sha256"
#: mode bits that let another user write
_OTHERS_WRITE = stat.S_IWGRP | stat.S_IWOTH


class UnsafeFolder(PermissionError):
    """A folder for compiled code that another user could have written into."""


def _user(uid: int) -> str:
    try:
        import pwd
        return f"user id {uid} ({pwd.getpwuid(uid).pw_name})"
    except (ImportError, KeyError):
        return f"user id {uid}"


def private_folder(path: os.PathLike | str, remedy: str = "") -> Path:
    """The folder ``path`` for compiled code, made with mode 0700 if missing (its
    parents as ``mkdir -p``), checked by :func:`check_folder`; ``remedy`` is appended
    to the error's text (what else the user can do)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    check_folder(path, remedy)
    return path


def check_folder(path: os.PathLike | str, remedy: str = "") -> None:
    """Raise :class:`UnsafeFolder` unless ``path`` is a folder of this user's that no
    other user can write or replace (see the module's notes); close it (mode 0700) if
    it is this user's but open to others' writing."""
    path = Path(path)
    tail = f"; {remedy}" if remedy else ""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    except OSError as exc:
        if os.path.islink(path):
            raise UnsafeFolder(f"refusing to use {path} for compiled code: it is a "
                               f"symbolic link, not a folder of your own{tail}") from None
        if os.path.lexists(path) and not os.path.isdir(path):
            raise UnsafeFolder(f"refusing to use {path} for compiled code: it is not a "
                               f"folder{tail}") from None
        raise exc
    try:
        st = os.fstat(fd)
        me = os.geteuid()
        if st.st_uid != me:
            raise UnsafeFolder(
                f"refusing to use {path} for compiled code: it belongs to "
                f"{_user(st.st_uid)}, not to you ({_user(me)}), so a library in it may "
                f"not be yours; remove it{tail}")
        if st.st_mode & _OTHERS_WRITE:
            os.fchmod(fd, 0o700)
    finally:
        os.close(fd)
    parent = os.stat(path.parent)
    if parent.st_mode & stat.S_IWOTH and not parent.st_mode & stat.S_ISVTX:
        raise UnsafeFolder(
            f"refusing to use {path} for compiled code: {path.parent} is writable by "
            f"every user and not sticky, so another user could replace it{tail}")


def record_path(library: os.PathLike | str) -> Path:
    """``<library>.sha256``: where the SHA-256 of ``library`` is recorded."""
    library = Path(library)
    return library.with_name(library.name + RECORD_SUFFIX)


def _own_bytes(path: Path) -> bytes | None:
    """The content of ``path`` if it is a regular file of this user's that no one else
    can write (not followed if a symbolic link), else None."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if (not stat.S_ISREG(st.st_mode) or st.st_uid != os.geteuid()
                or st.st_mode & _OTHERS_WRITE):
            return None
        with os.fdopen(os.dup(fd), "rb") as fh:
            return fh.read()
    finally:
        os.close(fd)


def digest(path: os.PathLike | str) -> str:
    """The SHA-256 of the file ``path``, in hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


def record_text(hex_digest: str, library: os.PathLike | str) -> str:
    """The line of ``library``'s record: ``<sha256>  <file name>``."""
    return f"{hex_digest}  {Path(library).name}\n"


def verified(library: os.PathLike | str) -> bool:
    """Whether ``library`` and its record (:func:`record_path`) are regular files of
    this user's that no one else can write, and the record holds the library's
    SHA-256."""
    library = Path(library)
    data = _own_bytes(library)
    if data is None:
        return False
    record = _own_bytes(record_path(library))
    if record is None:
        return False
    expected = record.decode("ascii", "replace").split()
    return bool(expected) and expected[0] == hashlib.sha256(data).hexdigest()
