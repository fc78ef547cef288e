"""The interop commands: ``rendezvous export-ssp``, ``export-fmu`` and ``ecos-env``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from ..cli_common import EXIT_NOT_MET, ensure_fmus, fail, fmus_option, load_scenario


def _export_setup(scenario: str, fmu_dir: Path):
    """The scenario's case and up-to-date FMUs for an export command."""
    case = load_scenario(scenario).case
    ensure_fmus(fmu_dir)
    return case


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
    case = _export_setup(scenario, fmu_dir)
    path = ssp.export_ssp(case, fmu_dir, out_file)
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
    case = _export_setup(scenario, fmu_dir)
    path = container.container_fmu(case, fmu_dir, out_file)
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
