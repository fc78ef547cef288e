"""Point mass against 6-DOF on one start: both runs and the overlay figure.

:func:`run_both` flies a case once with the point-mass plant and once with the 6-DOF
JSBSim plant (f16 receiver, 737 tanker); :func:`plot_comparison` draws the overhead
view with both pairs of tracks, as the note's Fig. 2 overlays its point-mass and
6-DOF trajectories.  ``rendezvous run --compare`` uses them next to its other
outputs; ``tools/paper_results.py --figure`` redraws the figure shipped in the
documentation (:data:`DEFAULT_FIGURE`).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from .report import PLANT_LABELS
from .units import DEG, FPS, FT

PLANTS = ("point-mass", "jsbsim")
DEFAULT_FIGURE = Path(__file__).with_name("figures") / "fig2_pointmass_vs_6dof.png"


def run_both(case, engine: str = "reference", fmu_dir: Path = Path("fmus"),
             record_every: int = 8) -> dict:
    """plant -> Result of ``case`` with each plant (the same engine for both)."""
    from .engines import simulate_with

    return {plant: simulate_with(dataclasses.replace(case, plant=plant), engine, fmu_dir,
                            record_every=record_every)
            for plant in PLANTS}


def summary_line(plant: str, result) -> str:
    f = result.final
    t = f"{result.time:.1f} s" if result.rendezvous else f"no rendezvous ({result.sim_time:.0f} s)"
    return (f"{PLANT_LABELS[plant]:<26} rendezvous {t}; final distance {f['distance'] / FT:.3g} ft, "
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
            ax.plot(e, n, color=colours[who], label=f"{who}, {PLANT_LABELS[plant]}", **styles[plant])
            if plant == "point-mass":
                psi = cols[f"{who}.heading"][0]
                ax.plot(e[0], n[0], marker=(3, 0, -math.degrees(psi)), ms=11,
                        color=colours[who], ls="none")
            ax.plot(e[-1], n[-1], "o", color=colours[who], ms=3.5)
    ax.set_xlabel("east, ft")
    ax.set_ylabel("north, ft")
    times = ", ".join(f"{PLANT_LABELS[p]} {r.time:.0f} s" if r.rendezvous else f"{PLANT_LABELS[p]} none"
                      for p, r in results.items())
    ax.set_title(f"{title}: point mass and 6-DOF\nrendezvous at {times}", fontsize=10)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
