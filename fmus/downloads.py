"""Files a self-contained build fetches from the package index (PyPI) with pip, and
their digests: the one way both runtimes (:mod:`fmus.runtime_bundle`,
:mod:`fmus.runtime_windows`) download into the build's cache folder."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Iterable, Optional, Tuple

__all__ = ["sha256", "pip_download"]


def sha256(path: Path) -> str:
    """The SHA-256 digest of the file ``path``, in hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def pip_download(args: Iterable[str], folder: Path, pattern: str,
                 requirement: Optional[str] = None) -> Tuple[Optional[Path], str]:
    """``pip download -q --no-deps ARGS`` (with ``requirement`` as a requirements file
    when given, e.g. one that pins a hash) into a temporary folder inside ``folder``;
    the first file matching ``pattern`` is moved into ``folder``.  Returns (that file,
    or None when pip failed or fetched nothing; pip's last line of errors)."""
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        extra = []
        if requirement is not None:
            req = Path(tmp) / "requirement.txt"
            req.write_text(requirement)
            extra = ["-r", str(req)]
        proc = subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--no-deps",
                               *args, *extra, "-d", tmp],
                              capture_output=True, text=True, timeout=600)
        got = sorted(Path(tmp).glob(pattern))
        last = (proc.stderr.strip().splitlines() or [""])[-1]
        if proc.returncode != 0 or not got:
            return None, last
        os.replace(got[0], Path(folder) / got[0].name)
        return Path(folder) / got[0].name, last
