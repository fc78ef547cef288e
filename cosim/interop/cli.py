"""The interop commands: ``rendezvous export-ssp``, ``run-ssp``, ``export-fmu`` and
``ecos-env``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from ..cli_common import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_NOT_MET, EXIT_OK, ensure_fmus,
                          default_out_dir, fail, fmi_version_option, fmus_option,
                          load_scenario, prepare_out_dir)


def _check_out_file(out_file: Path, suffix: str) -> None:
    """``--out`` must name a regular file (or none yet) in a folder that can be written:
    checked before anything is exported (exit 2).  A device or a folder there is never
    replaced."""
    import os
    import tempfile

    if out_file.is_dir():
        fail(f"--out {out_file}: is a folder; give a file name (say, "
             f"{out_file / ('system' + suffix)})")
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


def _export_setup(scenario: str, fmu_dir: Path, out_file: Path, suffix: str, fmi: int = 2):
    """The scenario's case, a writable ``--out`` and up-to-date FMUs that instantiate
    and initialise with the scenario's parameters, as ``rendezvous run`` starts them (a
    broken one in ``--fmus``, say a syntax error in its script, exits 3 in one line)
    for an export command: what is exported would not run otherwise."""
    from .. import interrupts, system
    from ..master import FMUFailure, FMUFileError, MasterError

    case = load_scenario(scenario).case
    _check_out_file(out_file, suffix)
    ensure_fmus(fmu_dir, system.fmu_names(case), fmi)
    try:
        # Ctrl-C only noted while the FMUs' own code runs, acted on between instances
        with interrupts.held(), system.build_master(case, fmu_dir, fmi=fmi) as master:
            master.start()      # reads every model description, instantiates, initialises
    except FMUFileError as exc:
        fail(str(exc), EXIT_FAILED)
    except FMUFailure as exc:
        fail(str(exc).splitlines()[0], EXIT_FAILED)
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


def _export_command(name: str, short_help: str, suffix: str):
    """The options every export takes: SCENARIO, --out FILE (required), --fmus."""
    def decorate(function):
        function = fmus_option()(function)
        function = click.option("--out", "out_file", type=click.Path(path_type=Path),
                                required=True, help=f"the {suffix} file to write")(function)
        function = click.argument("scenario")(function)
        return click.command(name, short_help=short_help)(function)
    return decorate


@_export_command("export-ssp", "Write a scenario's system as an SSP 1.0 archive.", ".ssp")
@fmi_version_option()
def export_ssp(scenario: str, out_file: Path, fmu_dir: Path, fmi_version: int) -> None:
    """Write SCENARIO's system as an SSP 1.0 archive: the FMUs (their FMI 2.0 or, with
    --fmi-version 3, FMI 3.0 builds), components, connectors with units, connections
    and the scenario's parameter values (SSV parameter set 'scenario')."""
    from . import ssp
    case = _export_setup(scenario, fmu_dir, out_file, ".ssp", fmi_version)
    path = _export("SSP archive", out_file,
                   lambda: ssp.export_ssp(case, fmu_dir, out_file, fmi=fmi_version))
    click.echo(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB): parameter set "
               f"'{ssp.PARAMETER_SET}', step {case.step:g} s, stop time {case.stop_time:g} s")


@_export_command("export-fmu", "Write a scenario's whole system as one FMU.", ".fmu")
def export_fmu(scenario: str, out_file: Path, fmu_dir: Path) -> None:
    """Write SCENARIO's whole system as one FMU (fmpy's Container FMU, FMI 2.0
    co-simulation, fixed internal step = the scenario's step)."""
    from . import container
    case = _export_setup(scenario, fmu_dir, out_file, ".fmu")
    path = _export("container FMU", out_file,
                   lambda: container.container_fmu(case, fmu_dir, out_file))
    click.echo(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB): internal step "
               f"{case.step:g} s; run it with: fmpy simulate {out_file} --stop-time "
               f"{case.stop_time:g} --output-interval {case.step:g}")


@click.command("ecos-env", short_help="Print the shell exports for Ecos's programs.")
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


@click.command("run-ssp", short_help="Run an SSP 1.0 system on this project's master.")
@click.argument("ssp_file", metavar="FILE.ssp", type=click.Path(path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              help="output folder (default results/FILE/: the file's name without .ssp)")
@click.option("--step", type=float, help="communication step, s (default: the SSP's, from "
                                         "this project's annotation)")
@click.option("--stop-time", type=float,
              help="stop time, s (default: the SSP's DefaultExperiment stopTime)")
@click.option("--quiet", is_flag=True, help="no progress bar")
def run_ssp(ssp_file: Path, out_dir: Path | None, step: float | None,
            stop_time: float | None, quiet: bool) -> None:
    """Run the SSP 1.0 system FILE.ssp on this project's master (Jacobi, fixed step):
    its FMU components, connections and parameter bindings, to its default
    experiment's stop time, or to rendezvous when it has guidance, receiver and
    tanker components (as rendezvous run: results.csv, summary.json and the figures).

    Exit status: 0 rendezvous declared (without the rule: the run completed), 1 stop
    time reached without rendezvous, 2 invalid or unsupported SSP or arguments
    (also: malformed XML, a DTD or entity, members over the size limits), 3 an FMU
    failed or the machine (a full disk), 130 interrupted (the partial results are
    written)."""
    import tempfile

    from . import ssp_run
    from ..master import FMUFileError

    with tempfile.TemporaryDirectory(prefix="rendezvous_ssp_") as tmp:
        try:
            ssp = ssp_run.read_ssp(ssp_file, tmp)
            h, stop = ssp_run.step_and_stop(ssp, step, stop_time)
        except ssp_run.SspError as exc:
            fail(str(exc))
        except OSError as exc:          # the temporary folder: disk full, and the like
            fail(f"could not unpack {ssp_file.name}'s FMUs into the temporary folder {tmp}: "
                 f"{exc.strerror or exc}; free some space or set TMPDIR", EXIT_FAILED)
        except KeyboardInterrupt:
            click.echo("interrupted before the run started: nothing written", err=True)
            sys.exit(EXIT_INTERRUPTED)
        if ssp.ignored:
            click.echo(f"note: {len(ssp.ignored)} bound parameter(s) match no variable and "
                       f"are ignored (SSP 1.0): {', '.join(ssp.ignored[:10])}", err=True)
        given = out_dir is not None
        out_dir = out_dir or default_out_dir(ssp_file, "ssp")
        prepare_out_dir(out_dir, given)
        bar = None
        if not quiet:
            from tqdm import tqdm
            bar = tqdm(total=round(stop), unit="sim-s", dynamic_ncols=True,
                       bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s "
                                  "[{elapsed}<{remaining}]")
        last = [0.0]

        def progress(t):
            bar.update(t - last[0])
            last[0] = t
        try:
            case, result = ssp_run.run_ssp(ssp, h, stop, None if bar is None else progress)
        except ssp_run.SspError as exc:
            fail(str(exc))
        except FMUFileError as exc:
            fail(str(exc), EXIT_FAILED)
        finally:
            if bar is not None:
                bar.close()
    try:
        _write_ssp_outputs(out_dir, ssp, case, result)
    except OSError as exc:
        fail(f"could not write the outputs into {out_dir}: {exc.strerror or exc}",
             EXIT_FAILED)
    click.echo(f"  outputs in {out_dir}/")
    if result.error:
        click.echo(f"error: {result.error}", err=True)
        sys.exit(EXIT_INTERRUPTED if result.error.startswith("interrupted") else EXIT_FAILED)
    sys.exit(EXIT_OK if case is None or result.rendezvous else EXIT_NOT_MET)


def _write_ssp_outputs(out_dir: Path, ssp, case, result) -> None:
    """As rendezvous run writes them (with the rule), or the SI series and a summary."""
    import json

    from .. import report
    from ..master import deferred_interrupt
    from ..units import DEG, FPS2

    if case is not None:
        summary = report.run_summary(case.name, case.plant, result)
        with deferred_interrupt():
            report.write_csv(out_dir / "results.csv", result.columns)
            report.write_summary(out_dir / "summary.json", summary)
        if len(result.columns.get("time", [])) > 1:
            label = report.run_label(summary)
            report.plot_trajectory(out_dir / "trajectory.png", result.columns, label)
            report.plot_controls(out_dir / "controls.png", result.columns, label,
                                 case.guidance.turn_rate_max / DEG,
                                 case.guidance.accel_max / FPS2)
        click.echo(report.summary_table(summary))
        return
    from fmpy.util import write_csv
    from ..api import to_array

    summary = {"system": ssp.name, "sim_time_s": result.sim_time, "steps": result.steps,
               "wall_time_s": result.wall_time,
               "real_time_factor": (result.sim_time / result.wall_time
                                    if result.wall_time > 0 else None),
               "error": result.error}
    with deferred_interrupt():
        write_csv(out_dir / "results.csv", to_array(result.columns))
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    click.echo(f"  {ssp.name}: {result.steps} steps, {result.sim_time:g} s simulated, "
               f"{len(result.columns) - 1} outputs recorded (SI)")


COMMANDS = (export_ssp, run_ssp, export_fmu, ecos_env)
