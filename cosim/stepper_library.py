"""The C step loop's library: compile, cache and load ``native/stepper.c``.

The library makes every fmi2SetReal, fmi2DoStep, fmi2GetReal, fmi2GetInteger and
fmi2GetBoolean of a communication step (for an FMI 3.0 instance fmi3SetFloat64,
fmi3DoStep, fmi3GetFloat64, fmi3GetInt32 and fmi3GetBoolean) from C, through the FMUs'
own function pointers, in one ctypes call (:class:`cosim.stepper.CLoop` drives it).  Where it is
not available the master steps with :class:`cosim.stepper.PythonLoop`, which makes the
same FMI calls with the same values in the same order (same results, bit for bit).

The library is pure C (no libpython), compiled with the compiler the FMU build uses
(:func:`fmus.binary.find_compiler`: ``$CC``, else ``cc``, ``gcc`` or ``clang``) once
into the user's cache folder, ``$XDG_CACHE_HOME/rendezvous-fmi/`` (default
``~/.cache/rendezvous-fmi/``), named by a hash of its source and flags: a changed
source compiles again, concurrent processes (a campaign's workers) never load a
half-written file.  ``rendezvous build`` compiles it too, so a first run does not.
Where the cache folder cannot be written, or is not this user's alone, the library is
kept in ``rendezvous-fmi-<uid>`` of the temporary folder instead.  Either folder is
used only if it is private (:mod:`fmus.trusted`), and the library is loaded only if it
matches the SHA-256 recorded beside it when it was compiled; otherwise it is compiled
again (a truncated or foreign file is never mapped).

Set ``RENDEZVOUS_MASTER_LOOP=python`` to make the master use its Python loop.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import tempfile
import threading
from ctypes import POINTER, c_double, c_int, c_size_t, c_void_p
from pathlib import Path


SOURCE = Path(__file__).resolve().parent / "native" / "stepper.c"
#: No floating-point option that could change a value (the loop only copies doubles
#: and converts ints): the results are those of the Python loop, bit for bit.
CFLAGS = ("-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Wextra")
#: Environment variable: ``python`` makes the master use its Python loop.
LOOP_ENV = "RENDEZVOUS_MASTER_LOOP"


def cache_dir() -> Path:
    """``$XDG_CACHE_HOME/rendezvous-fmi`` (default ``~/.cache/rendezvous-fmi``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "rendezvous-fmi"


def library_name() -> str:
    """The library's file name: ``stepper_<hash of source and flags>.so``."""
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(" ".join(CFLAGS).encode())
    return f"stepper_{h.hexdigest()[:16]}.so"


def compile_library(folder: Path | None = None, cc: str | None = None) -> Path:
    """The compiled library in ``folder`` (default :func:`cache_dir`; made private if
    missing), compiled if it is not there yet, whole; its path.  Raises
    :class:`fmus.binary.CompilerMissing`, :class:`fmus.trusted.UnsafeFolder` (the folder
    is not this user's alone), OSError, or RuntimeError with the compiler's output."""
    from fmus import trusted
    from fmus.binary import compile_shared

    folder = trusted.private_folder(folder if folder is not None else cache_dir())
    return compile_shared(folder / library_name(), [SOURCE], CFLAGS, cc=cc,
                          what="the master's step loop")


def _bind(lib: ctypes.CDLL) -> ctypes.CDLL:
    sig = {
        "rfmi_stepper_new": (c_void_p, [c_size_t, c_size_t, c_int, c_size_t, c_void_p]),
        "rfmi_stepper_instance": (c_int, [c_void_p, c_size_t, c_int, c_void_p, c_void_p,
                                          c_size_t, c_size_t, c_void_p, c_void_p, c_size_t,
                                          c_void_p, c_size_t, c_void_p, c_size_t, c_void_p]),
        "rfmi_stepper_flat": (POINTER(c_double), [c_void_p]),
        "rfmi_stepper_picked": (POINTER(c_double), [c_void_p]),
        "rfmi_stepper_gather": (None, [c_void_p]),
        "rfmi_stepper_step": (c_int, [c_void_p, c_double, c_double]),
        "rfmi_stepper_failed_instance": (c_size_t, [c_void_p]),
        "rfmi_stepper_failed_call": (c_int, [c_void_p]),
        "rfmi_stepper_free": (None, [c_void_p]),
    }
    for name, (restype, argtypes) in sig.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes
    return lib


_LOCK = threading.Lock()
_LOADED: dict = {}      # "lib": the CDLL, or "error": why there is none (once per process)


def library() -> ctypes.CDLL | None:
    """The loaded library (compiled first if needed), or None when the master is to use
    its Python loop: ``RENDEZVOUS_MASTER_LOOP=python``, or no compiler, or the compile
    or the load failed (:func:`unavailable` says why).  Tried once per process."""
    if os.environ.get(LOOP_ENV, "").strip().lower() == "python":
        return None
    with _LOCK:
        if not _LOADED:
            try:
                _LOADED["lib"] = _bind(ctypes.CDLL(str(_compiled())))
            except Exception as exc:    # no compiler, a failed compile, a failed load
                _LOADED["error"] = " ".join(str(exc).split()) or type(exc).__name__
        return _LOADED.get("lib")


def _compiled() -> Path:
    """The library in the cache folder, or, if that cannot be written or is not this
    user's alone, in a private folder of this user's in the temporary directory."""
    try:
        return compile_library()
    except OSError as in_cache:
        try:
            return compile_library(fallback_dir())
        except OSError as in_tmp:
            raise OSError(f"{in_cache}; and in its place: {in_tmp}") from None


def fallback_dir() -> Path:
    """``rendezvous-fmi-<uid>`` in the temporary folder: the library's folder where
    :func:`cache_dir` cannot be used."""
    return Path(tempfile.gettempdir()) / f"rendezvous-fmi-{os.getuid()}"


def unavailable() -> str | None:
    """Why :func:`library` gave None (None if it gave the library or was not tried)."""
    if os.environ.get(LOOP_ENV, "").strip().lower() == "python":
        return f"{LOOP_ENV}=python"
    return _LOADED.get("error")


def prepare() -> str:
    """Compile the library now if it is not in the cache (``rendezvous build`` does, so
    that a first run does not); one line saying where it is, or why the master will use
    its Python loop."""
    lib = library()
    if lib is None:
        return f"Python (the C loop is not available: {unavailable()})"
    return f"C, {lib._name}"
