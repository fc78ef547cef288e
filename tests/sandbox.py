"""A machine without Python, for the self-contained FMUs' tests: a command run in a
private mount namespace (``unshare -m``, as root) in which every CPython
installation, libpython, site-packages folder and the project's checkout are
hidden (an empty tmpfs over a folder, ``/dev/null`` over a file), with an empty
environment."""

from __future__ import annotations

import glob
import os
import shlex
import shutil
import site
import subprocess
import sys
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[1]
#: Folders never hidden whole (a Python installed there is hidden by its parts).
SYSTEM_ROOTS = {Path("/"), Path("/usr"), Path("/usr/local"), Path("/opt")}


def hidden_paths() -> list:
    """Everything of Python on this machine: folders and files to hide."""
    found = set()
    for p in (sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix,
              *site.getsitepackages(), site.getusersitepackages(), CHECKOUT,
              os.path.expanduser("~/.pyenv"), os.path.expanduser("~/.local/lib")):
        path = Path(p).resolve()
        if path.exists() and path not in SYSTEM_ROOTS:
            found.add(path)
    for pattern in ("/usr/lib/python3*", "/usr/local/lib/python3*", "/usr/lib/*/libpython*",
                    "/usr/lib/libpython*", "/usr/local/lib/libpython*", "/lib/*/libpython*",
                    "/usr/bin/python*", "/usr/local/bin/python*", "/opt/*python*",
                    "/usr/lib/*/python3*"):
        found.update(Path(p).resolve() for p in glob.glob(pattern))
    found = {p for p in found if p.exists()}         # a dangling link hides nothing
    # a folder inside another hidden folder goes with it
    return sorted(p for p in found if not any(q != p and q in p.parents for q in found))


def available() -> str:
    """Why the sandbox cannot be made here ("" when it can)."""
    if os.geteuid() != 0:
        return "the sandbox needs root (a private mount namespace)"
    if not shutil.which("unshare"):
        return "the sandbox needs unshare (util-linux)"
    return ""


def run(argv, cwd, timeout=600, keep=()) -> subprocess.CompletedProcess:
    """``argv`` in the sandbox, with an empty environment.  ``keep``: folders that
    must stay visible (the test's own, when it lies inside a hidden one)."""
    keep = [Path(k).resolve() for k in keep]
    lines = ["set -e"]
    for p in hidden_paths():
        if any(k == p or p in k.parents for k in keep):
            raise RuntimeError(f"the sandbox would hide the test's folder {p}")
        if p.is_dir() and not p.is_symlink():
            lines.append(f"mount -t tmpfs -o size=1m,mode=0755 none {shlex.quote(str(p))}")
        else:
            lines.append(f"mount --bind /dev/null {shlex.quote(str(p))}")
    lines.append("exec env -i " + " ".join(shlex.quote(str(a)) for a in argv))
    return subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c",
                           "\n".join(lines)], cwd=cwd, capture_output=True, timeout=timeout,
                          env={"PATH": "/usr/sbin:/usr/bin:/sbin:/bin"})
