"""The ``rendezvous`` command line."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import click

from . import report, scenario as scenario_mod
from .units import DEG, FPS2

EXIT_RENDEZVOUS, EXIT_NO_RENDEZVOUS, EXIT_INVALID, EXIT_FMU_FAILED = 0, 1, 2, 3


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
@click.argument("scenario", required=False, default="fig2")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              help="output folder (default results/<scenario name>/)")
@click.option("--plant", type=click.Choice(scenario_mod.PLANTS),
              help="aircraft model for both aircraft (overrides the scenario)")
@click.option("--engine", type=click.Choice(["reference"]), default="reference",
              show_default=True, help="reference: the in-process simulation (no FMI)")
@click.option("--quiet", is_flag=True, help="no progress bar")
def run(scenario: str, out_dir: Path | None, plant: str | None, engine: str,
        quiet: bool) -> None:
    """Run SCENARIO (a TOML file or a shipped name; default fig2) to rendezvous."""
    try:
        sc = scenario_mod.load(scenario)
    except scenario_mod.ScenarioError as exc:
        _fail(str(exc))
    plant = plant or sc.plant
    if plant != "point-mass":
        _fail(f"--plant / simulation.plant = {plant!r}: only 'point-mass' is available "
              f"in this version")
    out_dir = out_dir or Path("results") / _slug(sc.case.name)
    out_dir.mkdir(parents=True, exist_ok=True)

    from .reference import simulate
    progress = None if quiet else _Progress(sc.case.stop_time)
    try:
        result = simulate(sc.case, progress=progress)
    finally:
        if progress is not None:
            progress.close()
    summary = report.summary_dict(sc.case.name, plant, result.rendezvous, result.time,
                                  result.sim_time, result.final, result.steps,
                                  result.wall_time, result.error)
    _write_outputs(out_dir, result.columns, summary, sc)
    click.echo(_summary_table(summary))
    click.echo(f"  outputs in {out_dir}/")
    if result.error:
        sys.exit(EXIT_FMU_FAILED if "interrupted" not in result.error else EXIT_NO_RENDEZVOUS)
    sys.exit(EXIT_RENDEZVOUS if result.rendezvous else EXIT_NO_RENDEZVOUS)


def _write_outputs(out_dir: Path, columns: dict, summary: dict, sc) -> None:
    report.write_csv(out_dir / "results.csv", columns)
    report.write_summary(out_dir / "summary.json", summary)
    if len(columns.get("time", [])) > 1:
        g = sc.case.guidance
        report.plot_trajectory(out_dir / "trajectory.png", columns, sc.case.name)
        report.plot_controls(out_dir / "controls.png", columns, sc.case.name,
                             g.turn_rate_max / DEG, g.accel_max / FPS2)


if __name__ == "__main__":  # pragma: no cover
    main()
