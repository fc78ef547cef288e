"""The ``rendezvous`` command line."""

from __future__ import annotations

import os
import sys

from . import interrupts

# Started as the rendezvous program: Ctrl-C is noted from here on (the imports below
# take a few tenths of a second), and acted on once a command runs (_Main).
if __name__ == "__main__" or os.path.basename(sys.argv[0]) == "rendezvous":
    interrupts.hold()

import dataclasses  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import click  # noqa: E402

from . import engines, report, scenario as scenario_mod  # noqa: E402
from .master import FMUFileError  # noqa: E402
from .units import DEG, FPS2  # noqa: E402

from .cli_common import (EXIT_FAILED as EXIT_FMU_FAILED, EXIT_INTERRUPTED,  # noqa: E402
                         EXIT_INVALID, EXIT_NOT_MET as EXIT_NO_RENDEZVOUS,
                         EXIT_OK as EXIT_RENDEZVOUS, ensure_fmus, fail as _fail,
                         default_out_dir, fmi_version_option, fmus_option, load_scenario,
                         lock_out_dir,
                         prepare_out_dir, unlock_out_dirs)


class _Progress:
    """tqdm bar over simulated time with real-time factor and range.

    The bar is shown at once; its clock starts with the first simulated second, so
    that the time to the stop time is estimated from the stepping alone, not from the
    start of the FMU instances before it."""

    def __init__(self, total: float, file=None):
        from tqdm import tqdm
        import time
        self._time = time.perf_counter
        self.t0 = self.t_first = None
        self.bar = tqdm(total=round(total), unit="sim-s", dynamic_ncols=True, file=file,
                        bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}{postfix}]")
        self.last = 0.0

    def __call__(self, t: float, rng: float) -> None:
        if self.t0 is None:        # the first step: from here on the rate is the run's
            self.t0, self.t_first = self._time(), t
            self.bar.unpause()
        wall = self._time() - self.t0
        self.bar.update(t - self.last)
        self.last = t
        rtf = (t - self.t_first) / wall if wall > 0 else 0
        self.bar.set_postfix_str(f"RTF {rtf:.0f}x, "
                                 f"range {rng / 0.3048:,.0f} ft", refresh=False)

    def close(self) -> None:
        self.bar.close()


class _Main(click.Group):
    """The ``rendezvous`` group: Ctrl-C ends every command with exit 130 (click's own
    handling prints "Aborted!" and exits 1, which here means "no rendezvous").
    ``run`` keeps Ctrl-C held from the start (it acts on it between its phases and
    steps); every other command gets Python's KeyboardInterrupt back."""

    def resolve_command(self, ctx, args):
        name, cmd, rest = super().resolve_command(ctx, args)
        if cmd is not run:
            interrupts.release()
        return name, cmd, rest

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(EXIT_INTERRUPTED)


@click.group(cls=_Main)
@click.version_option(package_name="rendezvous-fmi")
def main() -> None:
    """Aerial-refueling rendezvous: adaptive-PN guidance as FMI co-simulation."""


@main.command(short_help="Build the FMUs.")
@fmus_option("folder for the .fmu files")
@click.option("--out", "old_out_dir", type=click.Path(file_okay=False, path_type=Path),
              hidden=True)                                   # the former name of --fmus
@click.option("--self-contained", "self_contained", is_flag=True,
              help="bundle a Python runtime into every FMU: it then runs on machines "
                   "without Python")
@click.option("--platforms", default="linux64", show_default=True, metavar="LIST",
              help="with --self-contained: the platforms each FMU carries a binary and "
                   "runtime for, comma-separated (linux64, win64)")
@click.argument("names", nargs=-1)
def build(fmu_dir: Path, old_out_dir: Path | None, names: tuple, self_contained: bool,
          platforms: str) -> None:
    """Build the FMUs (all, each as FMI 2.0 and as FMI 3.0 NAMEFmi3, or the NAMES given):
    pythonfmu slaves with the project's own binary, compiled with the machine's C
    compiler."""
    from fmus import build as build_mod
    out_dir = old_out_dir or fmu_dir
    t0 = time.perf_counter()
    try:
        from fmus import runtime_bundle
        wanted = runtime_bundle.check_platforms(platforms.split(","))
        if wanted != runtime_bundle.PLATFORMS[:1] and not self_contained:
            _fail(f"--platforms {platforms}: a win64 binary comes with the FMU's own Python "
                  f"runtime only: add --self-contained")
        paths = build_mod.build_fmus(out_dir, list(names) or None)
        if self_contained:
            paths = runtime_bundle.make_self_contained_all([(p, p) for p in paths], wanted)
    except build_mod.BuildError as exc:      # runtime_bundle.BundleError among them
        _fail(str(exc))
    for p in paths:
        click.echo(f"  {p}  ({p.stat().st_size / 1024:.0f} KiB)")
    click.echo(f"built {len(paths)} FMU(s) in {time.perf_counter() - t0:.2f} s")
    from . import stepper_library
    click.echo(f"master's step loop: {stepper_library.prepare()}")


@main.command(short_help="Run a scenario to rendezvous; write its results and figures.")
@click.argument("scenario", required=False, default="fig2")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              help="output folder (default results/SCENARIO/: the shipped name, or the "
                   "file's name without .toml)")
@click.option("--plant", type=click.Choice(scenario_mod.PLANTS),
              help="aircraft model for both aircraft (overrides the scenario)")
@click.option("--engine", type=click.Choice(engines.ENGINES), default="fmi",
              show_default=True,
              help="fmi: the FMUs under the fmpy master; reference: the in-process "
                   "simulation of the same models (no FMI)")
@click.option("--coupling", type=click.Choice(["jacobi", "gauss-seidel"]), default="jacobi",
              show_default=True, help="master coupling (fmi engine)")
@fmus_option()
@fmi_version_option()
@click.option("--quiet", is_flag=True, help="no progress bar")
@click.option("--compare", is_flag=True,
              help="also fly the other plant (point mass or 6-DOF) and write "
                   "pointmass_vs_6dof.png overlaying both runs' tracks")
def run(scenario: str, out_dir: Path | None, plant: str | None, engine: str, coupling: str,
        fmu_dir: Path, fmi_version: int, quiet: bool, compare: bool) -> None:
    """Run SCENARIO (a TOML file or a shipped name; default fig2) to rendezvous.

    Exit status: 0 rendezvous declared, 1 stop time reached without it, 2 invalid
    scenario or arguments, 3 an FMU failed, 130 interrupted (Ctrl-C)."""
    # Ctrl-C is noted, and acted on between the phases of _run and between the
    # master's steps: never inside an FMU or a file being written (cosim.interrupts)
    try:
        with interrupts.held():
            _run(scenario, out_dir, plant, engine, coupling, fmu_dir, quiet, compare,
                 fmi_version)
    finally:
        unlock_out_dirs()
        interrupts.finish()     # an error exit too: its ending is decided


def _run(scenario: str, out_dir: Path | None, plant: str | None, engine: str,
         coupling: str, fmu_dir: Path, quiet: bool, compare: bool, fmi: int = 2) -> None:
    from . import api
    sc = load_scenario(scenario)
    plant = plant or sc.plant
    case = dataclasses.replace(sc.case, plant=plant)
    if compare and len(api.own_fmus(case)) == 2:
        _fail("--compare flies the project's aircraft on the other plant (point mass or "
              "6-DOF), but both fly own FMUs ('receiver.fmu', 'tanker.fmu'): both runs "
              "would be the same; leave --compare out")
    from . import plot_worker
    figures = plot_worker.start()   # imports matplotlib on the other core meanwhile
    try:
        _run_scenario(scenario, sc, case, plant, out_dir, engine, coupling, fmu_dir, quiet,
                      compare, figures, fmi)
    finally:
        if figures is not None:
            figures.close()


def _run_scenario(typed: str, sc, case, plant: str, out_dir: Path | None, engine: str,
                  coupling: str, fmu_dir: Path, quiet: bool, compare: bool, figures,
                  fmi: int = 2) -> None:
    from . import api, plot_worker
    given = out_dir is not None
    out_dir = out_dir or default_out_dir(typed, "scenario")
    prepare_out_dir(out_dir, given)    # before the run: a run that cannot be saved
    lock_out_dir(out_dir, given)       # one run at a time per output folder

    progress = None
    holder: dict = {}     # the master, once made: its series survive a Ctrl-C
    result = None
    t_start = time.perf_counter()
    try:
        interrupts.check()
        try:
            progress = None if quiet else _Progress(sc.case.stop_time)
            result = _simulate(case, plant, engine, coupling, fmu_dir, progress, holder, fmi)
        finally:
            if progress is not None:
                progress.close()
        interrupts.check()
    except KeyboardInterrupt:   # outside the master's loop: start-up, build, wrap-up
        result = _interrupted_result(holder.get("master"), time.perf_counter() - t_start,
                                     result)
    except FMUFileError as exc:  # a broken FMU in --fmus: the installation
        result = _interrupted_result(holder.get("master"), time.perf_counter() - t_start)
        log = "".join(f"\n    {line}" for line in exc.log[-20:])
        result = dataclasses.replace(result, error=str(exc) + (f"\n  log:{log}" if log else ""))
        _save_summary(out_dir, sc, plant, result)
        _fail(str(exc), EXIT_FMU_FAILED)
    summary = _summary(sc, plant, result)
    interrupted = summary["ending"] == "interrupted"
    phase = "output writing"
    try:
        _write_outputs(out_dir, result.columns, summary, sc, figures)
        click.echo(report.summary_table(summary))
        if compare and not result.error:
            phase = "the --compare run"
            from . import compare as compare_mod
            other = "point-mass" if plant == "jsbsim" else "jsbsim"
            results = {plant: result}
            results[other] = _run_plant(case, other, engine, coupling, fmu_dir, fmi)
            if results[other].error and results[other].error.startswith("interrupted"):
                raise KeyboardInterrupt
            with interrupts.allowed():
                ordered = {p: results[p] for p in compare_mod.PLANTS}
                compare_mod.plot_comparison(out_dir / "pointmass_vs_6dof.png", ordered,
                                            sc.case.name)
            click.echo(f"  compared with: {compare_mod.summary_line(other, results[other])}"
                       + "".join(f" ({k}: the same own FMU in both runs)"
                                 for k in api.own_fmus(case)))
        interrupts.check()
    except OSError as exc:      # disk full, the folder removed or made read-only meanwhile
        _fail(f"could not write the outputs ({phase}) into {out_dir}: "
              f"{exc.strerror or exc}; free some space or give another --out", EXIT_FMU_FAILED)
    except plot_worker.FigureError as exc:  # matplotlib failed (results.csv is written)
        _fail(f"could not draw the figures into {out_dir}: {exc}", EXIT_FMU_FAILED)
    except KeyboardInterrupt:
        # after the run: results.csv and summary.json are complete (Ctrl-C is only
        # noted while they are written); the summary now says the command was interrupted
        if not interrupted:
            interrupted = True
            summary.update(error=f"interrupted during {phase}", ending="interrupted")
            report.write_summary(out_dir / "summary.json", summary)
    click.echo(f"  outputs in {out_dir}/")
    if interrupts.finish() and not interrupted:   # the last moment Ctrl-C is acted on
        interrupted = True
        summary.update(error="interrupted after the outputs were written",
                       ending="interrupted")
        report.write_summary(out_dir / "summary.json", summary)
    if interrupted:
        click.echo(f"{summary['error']}: partial results in {out_dir}/", err=True)
        sys.exit(EXIT_INTERRUPTED)
    if result.error:
        click.echo(f"error: {result.error}", err=True)
        sys.exit(EXIT_FMU_FAILED)
    sys.exit(EXIT_RENDEZVOUS if result.rendezvous else EXIT_NO_RENDEZVOUS)


def _summary(sc, plant: str, result) -> dict:
    """summary.json's fields for ``result``, with how the run ended (``ending``)."""
    return report.run_summary(sc.case.name, plant, result)


def _save_summary(out_dir: Path, sc, plant: str, result) -> None:
    """results.csv (what was recorded) and summary.json of a run that ended before its
    outputs are written as usual (an FMU that cannot be loaded)."""
    try:
        report.write_csv(out_dir / "results.csv", result.columns)
        report.write_summary(out_dir / "summary.json", _summary(sc, plant, result))
    except OSError:
        pass     # the error itself is what the user needs to see


def _simulate(case, plant: str, engine: str, coupling: str, fmu_dir: Path, progress,
              holder: dict, fmi: int = 2):
    """One run of ``case``; the master goes into ``holder`` as soon as it exists.  An
    FMU in ``fmu_dir`` that cannot be opened raises FMUFileError."""
    from . import api, system
    from .master import MasterError
    try:
        if engine == "reference":   # no FMU: Ctrl-C may land anywhere in its loop
            with interrupts.allowed():
                return api.simulate(case, engine, coupling, fmu_dir, build=False,
                                    progress=progress)
        with interrupts.allowed():  # the build runs in subprocesses: Ctrl-C stops it at once
            ensure_fmus(fmu_dir, system.fmu_names(case), fmi)
        return api.simulate(case, engine, coupling, fmu_dir, build=False, progress=progress,
                            on_master=lambda m: holder.__setitem__("master", m),
                            fmi_version=fmi)
    except FMUFileError:
        raise
    except scenario_mod.ScenarioError as exc:   # e.g. an aircraft FMU on --engine reference
        _fail(str(exc))
    except MasterError as exc:
        _fail(str(exc))


def _interrupted_result(master, wall_time: float, result=None):
    """What a run interrupted outside the master's own loop leaves: the series the
    master recorded (if it got that far), no end state.  (Also the result of a run
    whose FMU could not be loaded, with that error instead.)"""
    from .case import Result
    if result is not None:   # the run itself had finished
        error = result.error if result.error and result.error.startswith("interrupted") \
            else "interrupted after the run" + (f" ({result.error})" if result.error else "")
        return dataclasses.replace(result, error=error)
    columns = dict(getattr(master, "columns", None) or {"time": []})
    t = columns["time"][-1] if columns["time"] else 0.0
    steps = int(round(t / master.step)) if master is not None else 0
    error = f"interrupted at t = {t:.4f} s" if master is not None else \
        "interrupted before the run started"
    return Result(columns, False, None, t, steps, wall_time, {}, error)


def _run_plant(case, plant: str, engine: str, coupling: str, fmu_dir: Path, fmi: int = 2):
    """``case`` flown with ``plant`` (no progress bar), for --compare: through the API,
    so an aircraft with its own FMU flies it in this run too."""
    from . import api
    return api.simulate(dataclasses.replace(case, plant=plant), engine, coupling, fmu_dir,
                        fmi_version=fmi)


@main.command(short_help="Time a scenario: in-process, through the FMUs, 6-DOF, whole run.")
@click.argument("scenario", required=False, default="fig2")
@fmus_option("where the FMUs are (built there if missing or stale)")
@click.option("--repeat", type=click.IntRange(min=1), default=3, show_default=True,
              help="runs of each engine, interleaved (best and median printed)")
@click.option("--no-sixdof", is_flag=True, help="skip the 6-DOF runs (about 10 s)")
@click.option("--no-command", is_flag=True,
              help="skip timing the whole rendezvous run command")
@fmi_version_option()
def bench(scenario: str, fmu_dir: Path, repeat: int, no_sixdof: bool, no_command: bool,
          fmi_version: int) -> None:
    """Time SCENARIO (default fig2) in-process and through the FMUs and the fmpy master
    (interleaved), the 6-DOF plant through the FMUs, and the whole rendezvous run
    command, with the machine's load average beside them.  Figures are CPU time of the
    run (robust on a shared machine) with the wall time beside it.  The campaign
    figure: python tools/bench_campaign.py.

    A scenario with an own aircraft FMU ([receiver.fmu], [tanker.fmu]) is timed
    through the FMUs only (the in-process engine cannot fly it); the figures that
    need the in-process engine or the project's 6-DOF plant say so instead."""
    from . import benchmark, system
    from .master import MasterError
    sc = load_scenario(scenario)
    case = sc.case
    note = benchmark.in_process_note(case)
    ensure_fmus(fmu_dir, fmi=fmi_version)
    if not no_sixdof and note is None:
        ensure_fmus(fmu_dir, system.FMU_NAMES_6DOF, fmi_version)
    instances = len(system.components(case, fmu_dir))
    click.echo(f"rendezvous bench: {case.name}, {repeat} run(s) of each engine, interleaved"
               + (f", FMI {fmi_version}.0 FMUs" if fmi_version != 2 else ""))
    click.echo(f"  {benchmark.load_text()} (before)")
    try:
        ref, fmi, same = benchmark.measure_engines(case, fmu_dir, repeat, fmi_version)
    except (FMUFileError, RuntimeError) as exc:   # a broken FMU in --fmus, a failed run
        _fail(str(exc), EXIT_FMU_FAILED)
    except MasterError as exc:
        _fail(str(exc))
    click.echo(f"  {fmi.steps} steps of {case.step:g} s, {fmi.sim_time:.1f} s simulated")
    from . import stepper_library
    click.echo(f"  master's step loop: {stepper_library.prepare()}")
    for line in benchmark.engine_lines(ref, fmi, same, instances, note):
        click.echo(line)
    click.echo(f"  {benchmark.load_text()}")
    if not no_sixdof and note is not None:
        click.echo(f"  {'6-DOF (the project plant):':34s} not measured: the scenario flies "
                   f"an own aircraft FMU")
    elif not no_sixdof:
        try:
            six_fmu, six_ref = benchmark.measure_sixdof(case, fmu_dir, fmi_version)
        except (FMUFileError, RuntimeError) as exc:
            _fail(str(exc), EXIT_FMU_FAILED)
        except MasterError as exc:
            _fail(str(exc))
        for line in benchmark.sixdof_lines(six_fmu, six_ref):
            click.echo(line)
        click.echo(f"  {benchmark.load_text()}")
    if not no_command:
        try:
            walls, cpus = benchmark.measure_command(scenario, fmu_dir, repeat, fmi_version)
        except RuntimeError as exc:
            _fail(str(exc), EXIT_FMU_FAILED)
        for line in benchmark.command_lines(scenario, walls, cpus):
            click.echo(line)
        click.echo(f"  {benchmark.load_text()} (after)")


def _write_outputs(out_dir: Path, columns: dict, summary: dict, sc, figures=None) -> None:
    """results.csv and summary.json (Ctrl-C held back until both are written), then
    the figures (Ctrl-C stops them at once: each is written whole or not at all).
    With ``figures`` (a :class:`cosim.plot_worker.Worker`) the figures are drawn in
    that process while the files are written; the outcome is the same."""
    plotted = len(columns.get("time", [])) > 1
    g = sc.case.guidance
    args = (report.run_label(summary), g.turn_rate_max / DEG, g.accel_max / FPS2)
    if plotted and figures is not None:
        figures.draw(out_dir, columns, *args)
    with interrupts.deferred():
        report.write_csv(out_dir / "results.csv", columns)
        report.write_summary(out_dir / "summary.json", summary)
    if plotted:
        with interrupts.allowed():
            if figures is not None:
                figures.wait()
            else:
                _plot(out_dir, columns, *args)


def _plot(out_dir: Path, columns: dict, title: str, turn_rate_max_dps: float,
          accel_max_fps2: float) -> None:
    """The figures, drawn in this process; an error other than OSError (matplotlib's
    own) as FigureError, as from the worker."""
    from .plot_worker import FigureError, draw_figures
    try:
        draw_figures(out_dir, columns, title, turn_rate_max_dps, accel_max_fps2)
    except OSError:
        raise                   # reported as before: the outputs could not be written
    except Exception as exc:    # noqa: BLE001 - reported as the worker's are
        raise FigureError(f"{type(exc).__name__}: {exc}") from exc


@main.command("fmu-tables", short_help="Print or update the tables of the FMUs' variables.")
@click.option("--doc", type=click.Path(dir_okay=False, path_type=Path),
              help="document to update between its marker comments, such as "
                   "docs/fmu-variables.md (default: print the section)")
@click.option("--check", is_flag=True,
              help="with --doc: do not write, exit 1 if the section is stale")
@click.option("--fmus", "fmu_dir", type=click.Path(file_okay=False, path_type=Path),
              help="folder with the built FMUs (default: build them afresh in a temporary folder)")
@click.option("--readme", "old_doc", type=click.Path(dir_okay=False, path_type=Path),
              hidden=True)                                   # the former name of --doc
@click.option("--fmu-dir", "old_fmu_dir", type=click.Path(file_okay=False, path_type=Path),
              hidden=True)                                   # the former name of --fmus
def fmu_tables(doc: Path | None, check: bool, fmu_dir: Path | None,
               old_doc: Path | None, old_fmu_dir: Path | None) -> None:
    """Print the tables of the FMUs' variables generated from their model descriptions,
    or write them into a document between its marker comments.

    Exit status: 0 done (or up to date with --check), 1 stale (--check), 2 the
    document's markers are missing or out of order."""
    from fmus import scratch, tables
    doc = doc or old_doc
    fmu_dir = fmu_dir or old_fmu_dir
    with scratch.Folder("rendezvous_fmu_tables_") as tmp:    # removed, also after a kill
        if fmu_dir is None:
            from fmus.build import build_fmus
            build_fmus(tmp, tables.FMU_ORDER)
            fmu_dir = Path(tmp)
        section = tables.fmu_variables_section(fmu_dir)
        if doc is None:
            click.echo(section, nl=False)
            return
        try:
            stale = tables.current_section(doc.read_text(encoding="utf-8")) != section
            if check:
                if stale:
                    _fail(f"{doc}: the FMU variables section is stale; run "
                          f"rendezvous fmu-tables --doc {doc}", EXIT_NO_RENDEZVOUS)
                return
            changed = tables.update_document(doc, fmu_dir)
        except tables.MarkerError as exc:
            _fail(f"{doc}: {exc}", EXIT_INVALID)
    click.echo(f"{doc}: {'updated' if changed else 'already up to date'}")


# The wings' commands (the only import of a wing from the core).
from .campaigns.cli import COMMANDS as _CAMPAIGN_COMMANDS   # noqa: E402
from .interop.cli import COMMANDS as _INTEROP_COMMANDS      # noqa: E402

for _command in _CAMPAIGN_COMMANDS + _INTEROP_COMMANDS:
    main.add_command(_command)


if __name__ == "__main__":  # pragma: no cover
    main()
