"""What the win64 tests need from the machine: Wine, the mingw-w64 cross-compiler
and osslsigncode (Debian packages that ``.ci/run`` installs), and how Windows
programs under Wine name this machine's files."""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from urllib.parse import quote

from fmus import runtime_windows
from fmus.build import versioned_name

#: The FMI 3.0 FMU the session makes self-contained beside FMU_NAMES.
FMI3_NAME = versioned_name("RendezvousGuidance", 3)
#: Where Debian and others put the wine64 program (not on PATH on Debian).
WINE_FOLDERS = ("/usr/lib/wine", "/usr/lib/x86_64-linux-gnu/wine", "/usr/lib64/wine")


def wine_program():
    found = shutil.which("wine64")
    if found:
        return found
    for folder in WINE_FOLDERS:
        if os.access(Path(folder) / "wine64", os.X_OK):
            return str(Path(folder) / "wine64")
    return None


def missing() -> str:
    """Why the win64 tests cannot run here ("" when they can)."""
    lacking = [p for p, ok in (("wine64", wine_program()),
                               ("gcc-mingw-w64-x86-64", shutil.which(runtime_windows.CROSS_CC)),
                               ("osslsigncode", shutil.which(runtime_windows.SIGN_TOOL)))
               if not ok]
    if not lacking:
        return ""
    return (f"the win64 tests need the Debian packages {' '.join(lacking)} "
            f"(apt-get install {' '.join(lacking)}; .ci/run installs them)")


def windows_path(path) -> str:
    """The path Wine's Windows programs see for a Linux path (drive Z: is /)."""
    return "Z:" + str(Path(path).resolve()).replace("/", "\\")


def windows_uri(path) -> str:
    return "file:///Z:" + quote(str(Path(path).resolve()))
