"""The FMUs' own binary: compile it, and describe the Python it should run.

Every FMU carries ``binaries/linux64/<model>.so`` compiled from ``native/`` (the
same library for every FMU; only the file name differs) and
``resources/rendezvous_runtime.cfg``, which the binary reads at
``fmi2Instantiate``:

``guid``            the model description's guid (a mismatch fails instantiation)
``module``          the FMU script's module name
``python_library``  libpython of the Python that built the FMU (used by hosts
                    without Python; the user may edit it, or set
                    ``RENDEZVOUS_FMU_PYTHON_LIBRARY``)
``python_executable`` its ``sys.executable``: the embedded interpreter of that
                    library starts as if it were that program, so a venv's packages
                    are found (another library starts as its own installation)
``python_version``  its ``major.minor``
``site``            its site-packages folders, one per line (third-party
                    modules an FMU imports, such as jsbsim)

The C compiler is ``$CC`` if set, else the first of ``cc``, ``gcc``, ``clang`` on
``PATH``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import site
import stat
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path
from typing import Optional

from fmus import scratch, trusted

NATIVE = Path(__file__).resolve().parent / "native"
#: Sources of the FMI 2.0 binary, in compile order (bridge_instance.c: what the FMI 2.0
#: and 3.0 binaries share).
FMI2_SOURCES = ("fmi2_python.c", "bridge_instance.c", "python_runtime.c")
#: Sources of the FMI 3.0 binary, in compile order.
FMI3_SOURCES = ("fmi3_python.c", "bridge_instance.c", "python_runtime.c")
#: Headers the sources include.
HEADERS = ("bridge_instance.h", "python_runtime.h", "python_config_layout.h")
#: Python half of both binaries and its name inside an FMU's resources.
BRIDGE_SOURCE = Path(__file__).resolve().parent / "fmi_bridge.py"
BRIDGE_MODULE = "rendezvous_fmi_bridge"
RUNTIME_CONFIG = "rendezvous_runtime.cfg"
#: Platform folder of the binary inside an FMU (the only platform built here).
PLATFORM = "linux64"
#: The same platform in FMI 3.0's naming (binaries/<arch>-<os>/).
FMI3_PLATFORM = "x86_64-linux"
CFLAGS = ("-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Wextra",
          "-Wno-unused-parameter", "-Wno-format-truncation")
LIBS = ("-ldl", "-lpthread")


class CompilerMissing(RuntimeError):
    """No C compiler on this machine."""


def find_compiler() -> str:
    """The C compiler to use, or :class:`CompilerMissing` saying what to install."""
    cc = os.environ.get("CC")
    if cc:
        found = shutil.which(cc)
        if found:
            return found
        raise CompilerMissing(f"CC={cc} is not an executable on PATH")
    for name in ("cc", "gcc", "clang"):
        found = shutil.which(name)
        if found:
            return found
    raise CompilerMissing(
        "building an FMU needs a C compiler for its binary (the FMU's own FMI 2.0 "
        "library, fmus/native/), and none of cc, gcc, clang is on PATH: install one "
        "(Debian/Ubuntu: apt-get install gcc) or set CC")


def _digest(sources=FMI2_SOURCES) -> str:
    h = hashlib.sha256()
    for name in (*sources, *HEADERS):
        h.update(name.encode())
        h.update((NATIVE / name).read_bytes())
    h.update(" ".join((*CFLAGS, *LIBS)).encode())
    return h.hexdigest()[:16]


def compile_fmi2(out_dir: Path, cc: Optional[str] = None) -> Path:
    """Compile the FMI 2.0 binary into ``out_dir`` (``fmi2_python.so``); returns its path.

    Raises :class:`CompilerMissing`, or :class:`RuntimeError` with the compiler's
    output if the compilation fails.
    """
    return _compile(FMI2_SOURCES, "fmi2_python", out_dir, cc)


def compile_fmi3(out_dir: Path, cc: Optional[str] = None) -> Path:
    """Compile the FMI 3.0 co-simulation binary (``fmi3_python.c``) into ``out_dir``;
    returns its path.  Raises as :func:`compile_fmi2`."""
    return _compile(FMI3_SOURCES, "fmi3_python", out_dir, cc)


def _compile(sources, stem: str, out_dir: Path, cc: Optional[str]) -> Path:
    cc = cc or find_compiler()
    return compile_shared(Path(out_dir) / f"{stem}_{_digest(sources)}.so",
                          [NATIVE / s for s in sources], CFLAGS, LIBS, cc, "the FMU binary")


def compile_shared(out: Path, sources, cflags, libs=(), cc: Optional[str] = None,
                   what: str = "the library") -> Path:
    """The shared library ``out`` compiled from the C files ``sources`` with ``cflags``
    and ``libs``, unless it is there already, whole (its name should say what it was
    built from); returns ``out``.  Its folder must be this user's own
    (:func:`fmus.trusted.check_folder`); a library there is reused only if
    :func:`fmus.trusted.verified` (a truncated, zeroed or foreign file is compiled
    again), and a new one is recorded beside it.  Written under a name of this
    process's own and renamed into place, the record first, so concurrent builds never
    see a half-written library.  Raises :class:`CompilerMissing` (no ``cc`` given and
    none found), :class:`fmus.trusted.UnsafeFolder`, OSError, or RuntimeError with the
    compiler's output, naming ``what``."""
    out = Path(out)
    trusted.check_folder(out.parent)
    if trusted.verified(out):
        return out
    cc = cc or find_compiler()
    partial = scratch.partial_file(out)   # this process's own; stale ones removed
    record = trusted.record_path(out)
    record_partial = scratch.partial_file(record)
    cmd = [cc, *cflags, "-o", str(partial), *(str(s) for s in sources), *libs]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {what} failed ({' '.join(cmd)}):\n"
                               f"{proc.stderr[-4000:]}")
        mode = stat.S_IMODE(os.stat(partial).st_mode)
        os.chmod(partial, mode & ~0o022)  # writable by this user only, whatever the umask
        record_partial.write_text(trusted.record_text(trusted.digest(partial), out))
        os.replace(record_partial, record)
        os.replace(partial, out)
    finally:
        partial.unlink(missing_ok=True)
        record_partial.unlink(missing_ok=True)
    return out


def python_library() -> str:
    """Path of this Python's shared libpython, or "" if it is linked statically."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return ""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    path = Path(libdir) / name
    return str(path) if path.is_file() else ""


def site_folders() -> list:
    """This Python's site-packages folders (the venv's first)."""
    folders = []
    for d in [*site.getsitepackages(), site.getusersitepackages()]:
        if d and os.path.isdir(d) and d not in folders:
            folders.append(d)
    return folders


def runtime_config(guid: str, module: str) -> str:
    """Text of ``resources/rendezvous_runtime.cfg`` for an FMU built by this Python."""
    lines = [
        "# Read by the FMU's binary at fmi2Instantiate; written by 'rendezvous build'.",
        "# python_library is the libpython a host without Python loads; edit it, or set",
        "# RENDEZVOUS_FMU_PYTHON_LIBRARY, to use another Python (its site folders below",
        "# must hold the FMU's third-party modules).",
        f"guid={guid}",
        f"module={module}",
        f"python_library={python_library()}",
        f"python_executable={sys.executable}",
        f"python_version={sys.version_info.major}.{sys.version_info.minor}",
        *(f"site={d}" for d in site_folders()),
    ]
    return "\n".join(lines) + "\n"


def cache_dir() -> Path:
    """Where compiled binaries are kept between builds: ``rendezvous_fmu_binary_<uid>``
    in the temporary folder, made private and checked (:func:`fmus.trusted.private_folder`)."""
    return trusted.private_folder(
        Path(tempfile.gettempdir()) / f"rendezvous_fmu_binary_{os.getuid()}",
        "or set TMPDIR to a folder of your own")
