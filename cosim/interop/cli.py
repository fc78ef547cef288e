"""The interop commands: ``rendezvous export-ssp``, ``export-fmu`` and ``ecos-env``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from ..cli_common import (EXIT_FAILED, EXIT_NOT_MET, ensure_fmus, fail, fmus_option,
                          load_scenario)


def _check_out_file(out_file: Path) -> None:
    """``--out`` must name a regular file (or none yet) in a folder that can be written:
    checked before anything is exported (exit 2).  A device or a folder there is never
    replaced."""
    import os
    import tempfile

    if out_file.exists() and not out_file.is_file():
        fail(f"--out {out_file}: exists and is not a regular file; give a file name")
    try:
        out_file.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out_file.parent, prefix=".write_check_"):
            pass
    except OSError as exc:
        reason = exc.strerror or str(exc)
        if isinstance(exc, (NotADirectoryError, FileExistsError)):
            reason = "a file is in the way"
        fail(f"--out {out_file}: cannot write in {out_file.parent or os.curdir}: {reason}; "
             f"give another --out")


def _export_setup(scenario: str, fmu_dir: Path, out_file: Path):
    """The scenario's case, a writable ``--out`` and up-to-date FMUs that open (a broken
    one in ``--fmus`` exits 3 in one line) for an export command."""
    from .. import system
    from ..master import FMUFileError, MasterError

    case = load_scenario(scenario).case
    _check_out_file(out_file)
    ensure_fmus(fmu_dir)
    try:
        system.build_master(case, fmu_dir).close()   # reads every model description
    except FMUFileError as exc:
        fail(str(exc), EXIT_FAILED)
    except MasterError as exc:
        fail(str(exc))
    return case


def _export(what: str, out_file: Path, write):
    """``write()``, with an OS error (disk full, the folder gone) as one line, exit 3."""
    try:
        return write()
    except OSError as exc:
        fail(f"could not write the {what} {out_file}: {exc.strerror or exc}; free some "
             f"space or give another --out", EXIT_FAILED)


@click.command("export-ssp")
@click.argument("scenario")
@click.option("--out", "out_file", type=click.Path(dir_okay=False, path_type=Path),
              required=True, help="the .ssp file to write")
@fmus_option()
def export_ssp(scenario: str, out_file: Path, fmu_dir: Path) -> None:
    """Write SCENARIO's system as an SSP 1.0 archive: the FMUs, components,
    connectors with units, connections and the scenario's parameter values (SSV
    parameter set 'scenario')."""
    from . import ssp
    case = _export_setup(scenario, fmu_dir, out_file)
    path = _export("SSP archive", out_file, lambda: ssp.export_ssp(case, fmu_dir, out_file))
    click.echo(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB): parameter set "
               f"'{ssp.PARAMETER_SET}', step {case.step:g} s, stop time {case.stop_time:g} s")


@click.command("export-fmu")
@click.argument("scenario")
@click.option("--out", "out_file", type=click.Path(dir_okay=False, path_type=Path),
              required=True, help="the .fmu file to write")
@fmus_option()
def export_fmu(scenario: str, out_file: Path, fmu_dir: Path) -> None:
    """Write SCENARIO's whole system as one FMU (fmpy's Container FMU, FMI 2.0
    co-simulation, fixed internal step = the scenario's step)."""
    from . import container
    case = _export_setup(scenario, fmu_dir, out_file)
    path = _export("container FMU", out_file,
                   lambda: container.container_fmu(case, fmu_dir, out_file))
    click.echo(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB): internal step "
               f"{case.step:g} s; run it with: fmpy simulate {out_file} --stop-time "
               f"{case.stop_time:g} --output-interval {case.step:g}")


@click.command("ecos-env")
@click.argument("bin_dir", metavar="DIR", type=click.Path(file_okay=False, path_type=Path))
def ecos_env(bin_dir: Path) -> None:
    """Copy Ecos's ecos and proxyfmu programs (with their run bit) into DIR and print
    the shell exports that make them usable:
    eval "$(rendezvous ecos-env ~/.local/ecos-bin)".

    Exit status 1 if ecospy or its libraries cannot be found."""
    from .ecos import EcosUnavailable, shell_environment
    try:
        sys.stdout.write(shell_environment(bin_dir))
    except EcosUnavailable as exc:
        fail(str(exc), EXIT_NOT_MET)


COMMANDS = (export_ssp, export_fmu, ecos_env)
