"""What every ``rendezvous`` command shares: exit statuses, the error exit, folder
names from titles, the common options (``--fmus``, ``--fmi-version``) and scenario
loading."""

from __future__ import annotations

import errno
import sys
import tempfile
from pathlib import Path

import click

EXIT_OK, EXIT_NOT_MET, EXIT_INVALID, EXIT_FAILED = 0, 1, 2, 3
EXIT_INTERRUPTED = 130


def slug(name: str, default: str = "scenario") -> str:
    """A folder name for ``name``: lower case, runs of other characters as one ``_``."""
    keep = "".join(c if c.isalnum() else "_" for c in name.lower())
    return "_".join(p for p in keep.split("_") if p) or default


def default_out_dir(typed: str | Path, default: str) -> Path:
    """``results/<what the user typed>/``: a shipped name as it is (``table2_square``),
    a file by its name without the extension (``my_runs/calm.toml``: ``calm``)."""
    return Path("results") / slug(Path(typed).stem, default)


def fail(message: str, code: int = EXIT_INVALID):
    """Print ``error: message`` to stderr and exit with ``code``."""
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


def prepare_out_dir(out_dir: Path, given: bool) -> None:
    """Make ``out_dir`` and check that a file can be written in it, before any run;
    a folder that cannot be (a file in the way, read-only, a name too long) exits 2.
    ``given``: the folder came from --out (else from what was typed)."""
    fix = "give another --out" if given else f"give --out DIR"
    if out_dir.exists() and not out_dir.is_dir():
        fail(f"--out {out_dir}: exists and is not a folder; {fix}")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out_dir, prefix=".write_check_"):
            pass
    except OSError as exc:
        where = f"--out {out_dir}" if given else f"output folder {out_dir}"
        reason = exc.strerror or str(exc)
        if exc.errno in (errno.ENOTDIR, errno.EEXIST):
            reason += " (a file is in the way)"
        fail(f"{where}: cannot write there: {reason}; {fix}")


_LOCKS: list = []    # the output folders this process holds (until its run ends)


def lock_out_dir(out_dir: Path, given: bool) -> None:
    """Take ``out_dir`` for this process (an exclusive ``flock`` on the folder itself,
    released when the process ends, also when it is killed): a second run into the same
    folder exits 2 at once instead of mixing its outputs with the first one's."""
    import fcntl
    import os

    fd = os.open(out_dir, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        where = f"--out {out_dir}" if given else f"output folder {out_dir}"
        fail(f"{where}: another rendezvous run is writing into it; wait for that run to "
             f"end or give {'another --out' if given else '--out DIR'}")
    except OSError:     # a file system without locks: run unguarded
        os.close(fd)
        return
    _LOCKS.append(fd)


def unlock_out_dirs() -> None:
    """Give up the output folders :func:`lock_out_dir` took (at the end of a run)."""
    import os

    while _LOCKS:
        os.close(_LOCKS.pop())


def fmus_option(help: str = "where the FMUs are (built there if missing or stale)"):
    """The ``--fmus DIR`` option (default ``fmus``), passed as ``fmu_dir``."""
    return click.option("--fmus", "fmu_dir", type=click.Path(file_okay=False, path_type=Path),
                        default=Path("fmus"), show_default=True, help=help)


def fmi_version_option():
    """The ``--fmi-version {2,3}`` option (default 2), passed as ``fmi_version`` (an int):
    which FMI version of the FMUs the master flies."""
    from .slave import VERSIONS
    return click.option("--fmi-version", "fmi_version",
                        type=click.Choice([str(v) for v in VERSIONS]), default="2",
                        show_default=True, callback=lambda ctx, param, value: int(value),
                        help="FMI version of the FMUs flown: 2 (X.fmu) or 3 (XFmi3.fmu, "
                             "under fmpy's FMI 3.0 API; the same results)")


def load_scenario(name: str):
    """The scenario file or shipped scenario ``name``; an invalid one exits 2."""
    from . import scenario

    try:
        return scenario.load(name)
    except scenario.ScenarioError as exc:
        fail(str(exc))


def ensure_fmus(fmu_dir: Path, names=None, fmi: int = 2) -> None:
    """Build the FMUs (their FMI ``fmi`` builds) into ``fmu_dir`` if needed; a build
    failure exits 3."""
    from . import system

    try:
        system.ensure_fmus(fmu_dir, system.FMU_NAMES if names is None else names,
                           announce=lambda text: click.echo(text, err=True), fmi=fmi)
    except Exception as exc:   # a build failure is a broken installation
        fail(f"could not build the FMUs into {fmu_dir}: {exc}", EXIT_FAILED)
