"""Measure the note's cases and print them as markdown tables for the READMEs.

    python -m cosim.paper_results [--fmus DIR]

Table A (guidance documentation): the Fig. 2 and Table 2 starts in wind with the
in-process reference simulation, perfect tracking and 1 s command lags.
Table B (README): the Table 2 starts in wind through the FMUs and the fmpy master,
against the note's published figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

from . import reference, scenario, system
from .units import FPS, FT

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
            r = reference.simulate(with_lags(sc.case, tau), record_every=800)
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
        r = system.simulate(sc.case, fmu_dir, record_every=800)
        f = r.final
        t = f"{r.time:.1f}" if r.rendezvous else "no rendezvous"
        lines.append(f"| {sc.case.name} | {PAPER_TIMES[name]:.0f} | {t} | "
                     f"{f['distance'] / FT:.2g} | {math.degrees(f['heading_error']):.2g} | "
                     f"{f['airspeed_error'] / FPS:.2g} | {r.real_time_factor:.0f} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmus", type=Path, default=Path("fmus"))
    args = ap.parse_args(argv)
    print("Reference simulation (no FMI), point mass, 80 Hz:\n")
    print(reference_table())
    print("\nFMUs + fmpy master (Jacobi), point mass, 80 Hz:\n")
    print(fmu_table(args.fmus))


if __name__ == "__main__":
    main()
