"""Measure the note's cases and print them as markdown tables for the documentation.

    python tools/paper_results.py [--fmus DIR]          # tables A and B
    python tools/paper_results.py --plants [--fmus DIR] # table C
    python tools/paper_results.py --rtf N [SCENARIO]    # N timed 6-DOF runs (FMUs)
    python tools/paper_results.py --figure [SCENARIO] [--out PNG] [--engine fmi]

Table A (guidance documentation): the Fig. 2 and Table 2 starts in wind with the
in-process reference simulation, perfect tracking and 1 s command lags.
Table B: the Table 2 starts in wind through the FMUs and the fmpy master, against
the note's published figures.
Table C: the note, point mass and 6-DOF side by side for the Table 2 starts, through
the FMUs.  ``--figure`` redraws the point-mass against 6-DOF overlay of a start
(default Fig. 2) into the documentation's figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

from cosim import compare, reference, scenario, system
from cosim.units import DEG, FPS, FT

PAPER_TIMES = {"table2_square": 453.0, "table2_diamond": 316.0, "table2_circle": 496.0}
STARTS = ("fig2", "table2_square", "table2_diamond", "table2_circle")


def with_lags(case, tau: float):
    return dataclasses.replace(
        case, receiver=dict(case.receiver, turn_rate_tau=tau, accel_tau=tau),
        tanker=dict(case.tanker, turn_rate_tau=tau, accel_tau=tau))


def _row(label: str, r) -> str:
    f = r.final
    t = f"{r.time:.1f}" if r.rendezvous else f"no ({r.sim_time:.0f} s)"
    return (f"| {label} | {t} | {f['distance'] / FT:.2g} | "
            f"{math.degrees(f['heading_error']):.2g} | {f['airspeed_error'] / FPS:.2g} | "
            f"{f['min_distance'] / FT:.2g} |")


def reference_table() -> str:
    lines = ["| case | rendezvous at, s | final distance, ft | heading error, deg | "
             "airspeed error, ft/s | min distance, ft |", "|---|---|---|---|---|---|"]
    for name in STARTS:
        sc = scenario.load(name)
        for tau in (0.0, 1.0):
            r = reference.simulate_in_process(with_lags(sc.case, tau), record_every=800)
            lag = "perfect tracking" if tau == 0 else "1 s command lags"
            lines.append(_row(f"{sc.case.name}, wind, {lag}", r))
    return "\n".join(lines)


def fmu_table(fmu_dir: Path) -> str:
    system.ensure_fmus(fmu_dir)
    lines = ["| start | paper: time, s | this project: time, s | final distance, ft "
             "(paper < 19) | heading error, deg (paper < 0.01) | airspeed error, ft/s "
             "(paper < 0.7) | real-time factor |", "|---|---|---|---|---|---|---|"]
    for name in ("table2_square", "table2_diamond", "table2_circle"):
        sc = scenario.load(name)
        r = system.simulate_fmus(sc.case, fmu_dir, record_every=800)
        f = r.final
        t = f"{r.time:.1f}" if r.rendezvous else "no rendezvous"
        lines.append(f"| {sc.case.name} | {PAPER_TIMES[name]:.0f} | {t} | "
                     f"{f['distance'] / FT:.2g} | {math.degrees(f['heading_error']):.2g} | "
                     f"{f['airspeed_error'] / FPS:.2g} | {r.real_time_factor:.0f} |")
    return "\n".join(lines)


def plants_table(fmu_dir: Path) -> str:
    """Markdown table: the note, point mass and 6-DOF side by side for the Table 2
    starts in wind, through the FMUs and the fmpy master (Jacobi, 80 Hz)."""

    def cell(res, key, unit):
        return f"{res.final[key] / unit:.2g}"

    lines = ["| start | time, s: paper / point mass / 6-DOF | final distance, ft "
             "(paper < 19) | heading error, deg (paper < 0.01) | airspeed error, ft/s "
             "(paper < 0.7) | real-time factor |",
             "|---|---|---|---|---|---|"]
    for name, paper in PAPER_TIMES.items():
        sc = scenario.load(name)
        r = compare.run_both(sc.case, "fmi", fmu_dir, record_every=800)
        pm, six = r["point-mass"], r["jsbsim"]
        t = " / ".join(f"{x.time:.1f}" if x.rendezvous else "none" for x in (pm, six))
        lines.append(
            f"| {sc.case.name} | {paper:.0f} / {t} | "
            f"{cell(pm, 'distance', FT)} / {cell(six, 'distance', FT)} | "
            f"{cell(pm, 'heading_error', DEG)} / {cell(six, 'heading_error', DEG)} | "
            f"{cell(pm, 'airspeed_error', FPS)} / {cell(six, 'airspeed_error', FPS)} | "
            f"{pm.real_time_factor:.0f} / {six.real_time_factor:.0f} |")
    return "\n".join(lines)


def real_time_factors(name: str, fmu_dir: Path, repeats: int) -> list:
    """Real-time factors of ``repeats`` 6-DOF runs of ``name`` through the FMUs."""
    case = dataclasses.replace(scenario.load(name).case, plant="jsbsim")
    system.ensure_fmus(fmu_dir, system.FMU_NAMES_6DOF)
    return [system.simulate_fmus(case, fmu_dir).real_time_factor for _ in range(repeats)]


def figure(name: str, out: Path, engine: str, fmu_dir: Path) -> int:
    sc = scenario.load(name)
    results = compare.run_both(sc.case, engine, fmu_dir)
    for plant, res in results.items():
        print(compare.summary_line(plant, res))
    out.parent.mkdir(parents=True, exist_ok=True)
    compare.plot_comparison(out, results, sc.case.name)
    print(f"figure: {out} ({out.stat().st_size / 1024:.0f} KiB)")
    return 0 if all(r.rendezvous for r in results.values()) else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python tools/paper_results.py",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="fig2",
                    help="the start of --rtf and --figure (default fig2)")
    ap.add_argument("--fmus", type=Path, default=Path("fmus"))
    ap.add_argument("--plants", action="store_true",
                    help="table C: paper / point mass / 6-DOF (FMUs)")
    ap.add_argument("--rtf", type=int, metavar="N",
                    help="time N 6-DOF runs of SCENARIO through the FMUs")
    ap.add_argument("--figure", action="store_true",
                    help="draw SCENARIO's point mass against 6-DOF overlay")
    ap.add_argument("--out", type=Path, default=compare.DEFAULT_FIGURE,
                    help="figure path (PNG) of --figure")
    ap.add_argument("--engine", choices=("reference", "fmi"), default="reference",
                    help="--figure: reference (plain models in-process) or fmi (the FMUs)")
    args = ap.parse_args(argv)
    if args.plants:
        print(plants_table(args.fmus))
        return 0
    if args.rtf:
        rtf = real_time_factors(args.scenario, args.fmus, args.rtf)
        print(f"{args.scenario}, 6-DOF through the FMUs, real-time factor of {len(rtf)} runs: "
              + ", ".join(f"{x:.0f}" for x in rtf)
              + f" (median {sorted(rtf)[len(rtf) // 2]:.0f})")
        return 0
    if args.figure:
        return figure(args.scenario, args.out, args.engine, args.fmus)
    print("Reference simulation (no FMI), point mass, 80 Hz:\n")
    print(reference_table())
    print("\nFMUs + fmpy master (Jacobi), point mass, 80 Hz:\n")
    print(fmu_table(args.fmus))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
