"""The ``rendezvous`` command line."""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import click

from . import report, scenario as scenario_mod
from .master import deferred_interrupt
from .units import DEG, FPS2

EXIT_RENDEZVOUS, EXIT_NO_RENDEZVOUS, EXIT_INVALID, EXIT_FMU_FAILED = 0, 1, 2, 3
EXIT_INTERRUPTED = 130


def _slug(name: str) -> str:
    keep = "".join(c if c.isalnum() else "_" for c in name.lower())
    return "_".join(p for p in keep.split("_") if p) or "scenario"


def _fail(message: str, code: int = EXIT_INVALID):
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


def _summary_table(summary: dict) -> str:
    rows = [
        ("scenario", summary["scenario"]),
        ("plant", summary["plant"]),
        ("rendezvous", "yes" if summary["rendezvous"] else "no"),
        ("time to rendezvous, s", summary["time_s"]),
        ("simulated time, s", summary["sim_time_s"]),
        ("final distance, ft", summary["final_distance_ft"]),
        ("final heading error, deg", summary["final_heading_error_deg"]),
        ("final airspeed error, ft/s", summary["final_airspeed_error_fps"]),
        ("minimum distance, ft", summary["min_distance_ft"]),
        ("steps", summary["steps"]),
        ("wall time, s", summary["wall_time_s"]),
        ("real-time factor", summary["real_time_factor"]),
        ("error", summary["error"] or "none"),
    ]
    def fmt(v):
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.6g}"
        return str(v)
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {fmt(v)}" for k, v in rows)


class _Progress:
    """tqdm bar over simulated time with real-time factor and range."""

    def __init__(self, total: float):
        from tqdm import tqdm
        import time
        self._time = time.perf_counter
        self.t0 = self._time()
        self.bar = tqdm(total=round(total), unit="sim-s", dynamic_ncols=True,
                        bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}{postfix}]")
        self.last = 0.0

    def __call__(self, t: float, rng: float) -> None:
        wall = self._time() - self.t0
        self.bar.update(t - self.last)
        self.last = t
        self.bar.set_postfix_str(f"RTF {t / wall if wall > 0 else 0:.0f}x, "
                                 f"range {rng / 0.3048:,.0f} ft", refresh=False)

    def close(self) -> None:
        self.bar.close()


@click.group()
@click.version_option(package_name="rendezvous-fmi")
def main() -> None:
    """Aerial-refueling rendezvous: adaptive-PN guidance as FMI co-simulation."""


@main.command()
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("fmus"), show_default=True, help="folder for the .fmu files")
@click.argument("names", nargs=-1)
def build(out_dir: Path, names: tuple) -> None:
    """Build the FMUs (all, or the NAMES given): pythonfmu/pythonfmu3 slaves with the
    project's own binary, compiled with the machine's C compiler."""
    from fmus import build as build_mod
    t0 = time.perf_counter()
    try:
        paths = build_mod.build_fmus(out_dir, list(names) or None)
    except build_mod.BuildError as exc:
        _fail(str(exc))
    for p in paths:
        click.echo(f"  {p}  ({p.stat().st_size / 1024:.0f} KiB)")
    click.echo(f"built {len(paths)} FMU(s) in {time.perf_counter() - t0:.2f} s")


@main.command()
@click.argument("scenario", required=False, default="fig2")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              help="output folder (default results/<scenario name>/)")
@click.option("--plant", type=click.Choice(scenario_mod.PLANTS),
              help="aircraft model for both aircraft (overrides the scenario)")
@click.option("--engine", type=click.Choice(["fmi", "reference"]), default="fmi",
              show_default=True,
              help="fmi: the FMUs under the fmpy master; reference: the in-process "
                   "simulation of the same models (no FMI)")
@click.option("--coupling", type=click.Choice(["jacobi", "gauss-seidel"]), default="jacobi",
              show_default=True, help="master coupling (fmi engine)")
@click.option("--fmus", "fmu_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("fmus"), show_default=True,
              help="where the FMUs are (built there if missing or stale)")
@click.option("--quiet", is_flag=True, help="no progress bar")
@click.option("--compare", is_flag=True,
              help="also fly the other plant (point mass or 6-DOF) and write "
                   "pointmass_vs_6dof.png overlaying both runs' tracks")
def run(scenario: str, out_dir: Path | None, plant: str | None, engine: str, coupling: str,
        fmu_dir: Path, quiet: bool, compare: bool) -> None:
    """Run SCENARIO (a TOML file or a shipped name; default fig2) to rendezvous.

    Exit status: 0 rendezvous declared, 1 stop time reached without it, 2 invalid
    scenario or arguments, 3 an FMU failed, 130 interrupted (Ctrl-C)."""
    try:
        try:
            sc = scenario_mod.load(scenario)
        except scenario_mod.ScenarioError as exc:
            _fail(str(exc))
        plant = plant or sc.plant
        case = dataclasses.replace(sc.case, plant=plant)
        out_dir = out_dir or Path("results") / _slug(sc.case.name)
        out_dir.mkdir(parents=True, exist_ok=True)
    except KeyboardInterrupt:
        click.echo("interrupted before the run started: nothing written", err=True)
        sys.exit(EXIT_INTERRUPTED)

    progress = None
    holder: dict = {}     # the master, once made: its series survive a Ctrl-C
    result = None
    t_start = time.perf_counter()
    try:
        try:
            progress = None if quiet else _Progress(sc.case.stop_time)
            result = _simulate(case, plant, engine, coupling, fmu_dir, progress, holder)
        finally:
            if progress is not None:
                progress.close()
    except KeyboardInterrupt:   # outside the master's loop: start-up, build, wrap-up
        result = _interrupted_result(holder.get("master"), time.perf_counter() - t_start,
                                     result)
    interrupted = bool(result.error) and result.error.startswith("interrupted")
    summary = report.summary_dict(sc.case.name, plant, result.rendezvous, result.time,
                                  result.sim_time, result.final, result.steps,
                                  result.wall_time, result.error)
    phase = "output writing"
    try:
        _write_outputs(out_dir, result.columns, summary, sc)
        click.echo(_summary_table(summary))
        if compare and not result.error:
            phase = "the --compare run"
            from . import compare as compare_mod
            other = "point-mass" if plant == "jsbsim" else "jsbsim"
            results = {plant: result}
            results[other] = _run_plant(case, other, engine, fmu_dir)
            if results[other].error and results[other].error.startswith("interrupted"):
                raise KeyboardInterrupt
            ordered = {p: results[p] for p in compare_mod.PLANTS}
            compare_mod.plot_comparison(out_dir / "pointmass_vs_6dof.png", ordered,
                                        sc.case.name)
            click.echo(f"  compared with: {compare_mod.summary_line(other, results[other])}")
    except KeyboardInterrupt:
        # after the run: results.csv and summary.json are complete (written with Ctrl-C
        # held back); the summary now says the command was interrupted
        if not interrupted:
            interrupted = True
            summary["error"] = f"interrupted during {phase}"
            with deferred_interrupt():
                report.write_summary(out_dir / "summary.json", summary)
    click.echo(f"  outputs in {out_dir}/")
    if interrupted:
        click.echo(f"{summary['error']}: partial results in {out_dir}/", err=True)
        sys.exit(EXIT_INTERRUPTED)
    if result.error:
        click.echo(f"error: {result.error}", err=True)
        sys.exit(EXIT_FMU_FAILED)
    sys.exit(EXIT_RENDEZVOUS if result.rendezvous else EXIT_NO_RENDEZVOUS)


def _simulate(case, plant: str, engine: str, coupling: str, fmu_dir: Path, progress,
              holder: dict):
    """One run of ``case``; the master goes into ``holder`` as soon as it exists."""
    if engine == "reference":
        from .reference import simulate
        return simulate(case, progress=progress)
    from . import system
    from .master import MasterError
    try:
        system.ensure_fmus(fmu_dir, system.FMU_NAMES_6DOF if plant == "jsbsim"
                           else system.FMU_NAMES)
    except Exception as exc:   # a build failure is a broken installation
        _fail(f"could not build the FMUs into {fmu_dir}: {exc}", EXIT_FMU_FAILED)
    order = None if coupling == "jacobi" else system.GAUSS_SEIDEL_ORDER
    try:
        master = system.build_master(case, fmu_dir, order=order)
    except MasterError as exc:
        _fail(str(exc))
    holder["master"] = master
    with master:
        try:
            return system.run(case, master, progress=progress)
        except MasterError as exc:
            _fail(str(exc))


def _interrupted_result(master, wall_time: float, result=None):
    """What a run interrupted outside the master's own loop leaves: the series the
    master recorded (if it got that far), no end state."""
    from .case import Result
    if result is not None:   # the run itself had finished
        error = result.error if result.error and result.error.startswith("interrupted") \
            else "interrupted after the run" + (f" ({result.error})" if result.error else "")
        return dataclasses.replace(result, error=error)
    columns = dict(getattr(master, "columns", None) or {"time": []})
    t = columns["time"][-1] if columns["time"] else 0.0
    steps = int(round(t / master.step)) if master is not None else 0
    return Result(columns, False, None, t, steps, wall_time, {},
                  f"interrupted at t = {t:.4f} s")


def _run_plant(case, plant: str, engine: str, fmu_dir: Path):
    """``case`` flown with ``plant`` (no progress bar), for --compare."""
    case = dataclasses.replace(case, plant=plant)
    if engine == "reference":
        from .reference import simulate
        return simulate(case)
    from . import system
    system.ensure_fmus(fmu_dir, system.FMU_NAMES_6DOF if plant == "jsbsim" else system.FMU_NAMES)
    return system.simulate(case, fmu_dir)


@main.command()
@click.argument("scenario", required=False, default="fig2")
@click.option("--fmus", "fmu_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("fmus"), show_default=True)
def bench(scenario: str, fmu_dir: Path) -> None:
    """Time SCENARIO (default fig2) through the FMUs and the master, and the same
    models in-process, in one run; print both and what FMI costs."""
    from . import reference, system
    try:
        sc = scenario_mod.load(scenario)
    except scenario_mod.ScenarioError as exc:
        _fail(str(exc))
    system.ensure_fmus(fmu_dir)
    ref = reference.simulate(sc.case)
    fmi = system.simulate(sc.case, fmu_dir)
    if fmi.error:
        _fail(fmi.error, EXIT_FMU_FAILED)
    same = ref.columns == fmi.columns
    click.echo(f"scenario {sc.case.name}: {fmi.steps} steps of {sc.case.step:g} s, "
               f"{fmi.sim_time:.1f} s simulated, rendezvous {'yes' if fmi.rendezvous else 'no'}")
    click.echo(f"  in-process (no FMI):     wall {ref.wall_time:8.3f} s   "
               f"real-time factor {ref.real_time_factor:8.1f}   "
               f"{1e6 * ref.wall_time / ref.steps:7.1f} us/step")
    click.echo(f"  FMUs + fmpy master:      wall {fmi.wall_time:8.3f} s   "
               f"real-time factor {fmi.real_time_factor:8.1f}   "
               f"{1e6 * fmi.wall_time / fmi.steps:7.1f} us/step")
    click.echo(f"  FMI cost: {fmi.wall_time / ref.wall_time:.2f}x the in-process wall time "
               f"({1e6 * (fmi.wall_time - ref.wall_time) / fmi.steps / 6:.1f} us per FMU "
               f"instance per step, 6 instances)")
    click.echo(f"  results identical: {'yes' if same else 'NO'}")


def _export_setup(scenario: str, fmu_dir: Path):
    """The scenario's case and up-to-date FMUs for an export command."""
    from . import system
    try:
        sc = scenario_mod.load(scenario)
    except scenario_mod.ScenarioError as exc:
        _fail(str(exc))
    try:
        system.ensure_fmus(fmu_dir)
    except Exception as exc:
        _fail(f"could not build the FMUs into {fmu_dir}: {exc}", EXIT_FMU_FAILED)
    return sc.case


@main.command("export-ssp")
@click.argument("scenario")
@click.option("--out", "out_file", type=click.Path(dir_okay=False, path_type=Path),
              required=True, help="the .ssp file to write")
@click.option("--fmus", "fmu_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("fmus"), show_default=True,
              help="where the FMUs are (built there if missing or stale)")
def export_ssp(scenario: str, out_file: Path, fmu_dir: Path) -> None:
    """Write SCENARIO's system as an SSP 1.0 archive: the FMUs, components,
    connectors with units, connections and the scenario's parameter values (SSV
    parameter set 'scenario')."""
    from . import ssp
    case = _export_setup(scenario, fmu_dir)
    path = ssp.export_ssp(case, fmu_dir, out_file)
    click.echo(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB): parameter set "
               f"'{ssp.PARAMETER_SET}', step {case.step:g} s, stop time {case.stop_time:g} s")


@main.command("export-fmu")
@click.argument("scenario")
@click.option("--out", "out_file", type=click.Path(dir_okay=False, path_type=Path),
              required=True, help="the .fmu file to write")
@click.option("--fmus", "fmu_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("fmus"), show_default=True,
              help="where the FMUs are (built there if missing or stale)")
def export_fmu(scenario: str, out_file: Path, fmu_dir: Path) -> None:
    """Write SCENARIO's whole system as one FMU (fmpy's Container FMU, FMI 2.0
    co-simulation, fixed internal step = the scenario's step)."""
    from . import container
    case = _export_setup(scenario, fmu_dir)
    path = container.container_fmu(case, fmu_dir, out_file)
    click.echo(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB): internal step "
               f"{case.step:g} s; run it with: fmpy simulate {out_file} --stop-time "
               f"{case.stop_time:g} --output-interval {case.step:g}")


def _write_outputs(out_dir: Path, columns: dict, summary: dict, sc) -> None:
    """results.csv and summary.json (Ctrl-C held back until both are written), then
    the figures."""
    with deferred_interrupt():
        report.write_csv(out_dir / "results.csv", columns)
        report.write_summary(out_dir / "summary.json", summary)
    if len(columns.get("time", [])) > 1:
        g = sc.case.guidance
        report.plot_trajectory(out_dir / "trajectory.png", columns, sc.case.name)
        report.plot_controls(out_dir / "controls.png", columns, sc.case.name,
                             g.turn_rate_max / DEG, g.accel_max / FPS2)


from .sweep_cli import sweep as _sweep   # noqa: E402  (campaigns: cosim/sweep_cli.py)

main.add_command(_sweep)


if __name__ == "__main__":  # pragma: no cover
    main()
