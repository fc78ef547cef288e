"""Point mass against 6-DOF on one start: both runs and the overlay figure.

    python -m cosim.compare [SCENARIO] [--out PNG] [--engine reference|fmi] [--fmus DIR]
    python -m cosim.compare --table [--fmus DIR]     # the README's Table 2 comparison
    python -m cosim.compare [SCENARIO] --rtf N       # N timed 6-DOF runs through the FMUs

flies SCENARIO (default ``fig2``) once with the point-mass plant and once with the
6-DOF JSBSim plant (f16 receiver, 737 tanker), prints both end states, and draws
the overhead view with both pairs of tracks, as the note's Fig. 2 overlays its
point-mass and 6-DOF trajectories.  The default output is the figure shipped in
the README, ``cosim/figures/fig2_pointmass_vs_6dof.png``.  ``rendezvous run
--compare`` does the same next to its other outputs.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

from .units import DEG, FPS, FT

PLANTS = ("point-mass", "jsbsim")
LABELS = {"point-mass": "point mass", "jsbsim": "6-DOF (JSBSim f16 / 737)"}
DEFAULT_FIGURE = Path(__file__).with_name("figures") / "fig2_pointmass_vs_6dof.png"


def run_both(case, engine: str = "reference", fmu_dir: Path = Path("fmus"),
             record_every: int = 8) -> dict:
    """plant -> Result of ``case`` with each plant (the same engine for both)."""
    results = {}
    for plant in PLANTS:
        c = dataclasses.replace(case, plant=plant)
        if engine == "reference":
            from .reference import simulate
            results[plant] = simulate(c, record_every=record_every)
        else:
            from . import system
            system.ensure_fmus(fmu_dir, system.FMU_NAMES_6DOF if plant == "jsbsim"
                               else system.FMU_NAMES)
            results[plant] = system.simulate(c, fmu_dir, record_every=record_every)
    return results


def summary_line(plant: str, result) -> str:
    f = result.final
    t = f"{result.time:.1f} s" if result.rendezvous else f"no rendezvous ({result.sim_time:.0f} s)"
    return (f"{LABELS[plant]:<26} rendezvous {t}; final distance {f['distance'] / FT:.3g} ft, "
            f"heading error {f['heading_error'] / DEG:.2g} deg, airspeed error "
            f"{f['airspeed_error'] / FPS:.2g} ft/s; real-time factor "
            f"{result.real_time_factor:.0f}")


def plot_comparison(path: Path, results: dict, title: str) -> None:
    """Overhead view (east right, north up): receiver and tanker of every run, start
    triangles along the initial headings, end points as dots."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    styles = {"point-mass": dict(ls="-", lw=2.2, alpha=0.45),
              "jsbsim": dict(ls="--", lw=1.2, alpha=1.0)}
    colours = {"receiver": "tab:blue", "tanker": "tab:red"}
    for plant, res in results.items():
        cols = res.columns
        for who in ("receiver", "tanker"):
            e = [v / FT for v in cols[f"{who}.east"]]
            n = [v / FT for v in cols[f"{who}.north"]]
            ax.plot(e, n, color=colours[who], label=f"{who}, {LABELS[plant]}", **styles[plant])
            if plant == "point-mass":
                psi = cols[f"{who}.heading"][0]
                ax.plot(e[0], n[0], marker=(3, 0, -math.degrees(psi)), ms=11,
                        color=colours[who], ls="none")
            ax.plot(e[-1], n[-1], "o", color=colours[who], ms=3.5)
    ax.set_xlabel("east, ft")
    ax.set_ylabel("north, ft")
    times = ", ".join(f"{LABELS[p]} {r.time:.0f} s" if r.rendezvous else f"{LABELS[p]} none"
                      for p, r in results.items())
    ax.set_title(f"{title}: point mass and 6-DOF\nrendezvous at {times}", fontsize=10)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


PAPER_TIMES = {"table2_square": 453.0, "table2_diamond": 316.0, "table2_circle": 496.0}


def table(fmu_dir: Path) -> str:
    """Markdown table: the note, point mass and 6-DOF side by side for the Table 2
    starts in wind, through the FMUs and the fmpy master (Jacobi, 80 Hz)."""
    from . import scenario

    def cell(res, key, unit):
        return f"{res.final[key] / unit:.2g}"

    lines = ["| start | time, s: paper / point mass / 6-DOF | final distance, ft "
             "(paper < 19) | heading error, deg (paper < 0.01) | airspeed error, ft/s "
             "(paper < 0.7) | real-time factor |",
             "|---|---|---|---|---|---|"]
    for name, paper in PAPER_TIMES.items():
        sc = scenario.load(name)
        r = run_both(sc.case, "fmi", fmu_dir, record_every=800)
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
    from . import scenario, system

    case = dataclasses.replace(scenario.load(name).case, plant="jsbsim")
    system.ensure_fmus(fmu_dir, system.FMU_NAMES_6DOF)
    return [system.simulate(case, fmu_dir).real_time_factor for _ in range(repeats)]


def main(argv=None) -> int:
    from . import scenario

    ap = argparse.ArgumentParser(prog="python -m cosim.compare",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="fig2")
    ap.add_argument("--out", type=Path, default=DEFAULT_FIGURE, help="figure path (PNG)")
    ap.add_argument("--engine", choices=("reference", "fmi"), default="reference",
                    help="reference: the plain models in-process; fmi: the FMUs")
    ap.add_argument("--fmus", type=Path, default=Path("fmus"))
    ap.add_argument("--table", action="store_true",
                    help="print the README's paper / point mass / 6-DOF table (FMUs)")
    ap.add_argument("--rtf", type=int, metavar="N",
                    help="time N 6-DOF runs of SCENARIO through the FMUs")
    args = ap.parse_args(argv)
    if args.table:
        print(table(args.fmus))
        return 0
    if args.rtf:
        rtf = real_time_factors(args.scenario, args.fmus, args.rtf)
        print(f"{args.scenario}, 6-DOF through the FMUs, real-time factor of {len(rtf)} runs: "
              + ", ".join(f"{x:.0f}" for x in rtf)
              + f" (median {sorted(rtf)[len(rtf) // 2]:.0f})")
        return 0
    sc = scenario.load(args.scenario)
    results = run_both(sc.case, args.engine, args.fmus)
    for plant, res in results.items():
        print(summary_line(plant, res))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    plot_comparison(args.out, results, sc.case.name)
    print(f"figure: {args.out} ({args.out.stat().st_size / 1024:.0f} KiB)")
    return 0 if all(r.rendezvous for r in results.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
