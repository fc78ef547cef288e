"""Run outputs in the note's units: results.csv, summary.json and the figures.

Time series are recorded in SI under names ``<instance>.<variable>``; here they are
converted to ft, ft/s, deg, deg/s and ft/s^2, and every column name carries its unit
(``_nd`` marks a non-dimensional column).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from guidance_fmu import interface

from .units import DEG, FPS, FPS2, FT

#: SI unit as the FMUs declare it -> (file unit suffix, SI units per file unit)
FILE_UNITS = {
    "m": ("ft", FT), "m/s": ("fps", FPS), "m/s2": ("fps2", FPS2),
    "rad": ("deg", DEG), "rad/s": ("dps", DEG), "s": ("s", 1.0), "1": ("nd", 1.0),
}
#: SI units of the plant outputs a run can record (PointMassAircraft, JSBSimAircraft,
#: WindField declare the same in their model descriptions).
PLANT_UNITS = {
    "north": "m", "east": "m", "altitude": "m",
    "airspeed": "m/s", "groundspeed": "m/s", "v_north": "m/s", "v_east": "m/s",
    "wind_north": "m/s", "wind_east": "m/s",
    "heading": "rad", "bank": "rad", "pitch": "rad", "alpha": "rad", "beta": "rad",
    "yaw": "rad", "turn_rate": "rad/s", "accel": "m/s2", "throttle": "1",
}
#: variable name -> (unit suffix, SI units per file unit): the guidance outputs' units
#: from the guidance FMU's interface (``mode`` is an integer, non-dimensional), the
#: plants' from :data:`PLANT_UNITS`, time in seconds.
_UNITS = {name: FILE_UNITS[unit] for name, unit in (
    *((name, unit) for name, unit, _ in interface.OUTPUTS), ("mode", "1"), ("time", "s"),
    *PLANT_UNITS.items())}


def column_name(name: str) -> tuple[str, float]:
    """File column name and SI-per-file-unit factor for a recorded name."""
    variable = name.rsplit(".", 1)[-1]
    unit, factor = _UNITS.get(variable, ("si", 1.0))
    return f"{name.replace('.', '_')}_{unit}", factor


def write_csv(path: Path, columns: dict) -> None:
    """Write recorded SI columns as CSV in the note's units, ``repr`` precision
    (so that the same run gives a byte-identical file)."""
    names = list(columns)
    header, factors = zip(*(column_name(n) for n in names))
    data = [columns[n] for n in names]
    with atomic_file(path, newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        if all(set(map(type, values)) <= {float} for values in data):
            # Every value a plain float (as recorded): each column converted as one
            # map, v / f by f.__rtruediv__, and the rows joined without the csv
            # module, which would quote nothing (a float's repr has no comma, quote or
            # line break): the same bytes at two thirds of the time.
            cells = [map(repr, map(float(f).__rtruediv__, values))
                     for values, f in zip(data, factors)]
            fh.writelines([",".join(row) + "\n" for row in zip(*cells)])
        else:
            for row in zip(*data):
                w.writerow([repr(v / f) for v, f in zip(row, factors)])


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_file(path: Path, **kw):
    """A text file written under a temporary name in the same folder and renamed
    into place once complete: a reader never sees a half-written file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", **kw) as fh:
            yield fh
        os.chmod(tmp, 0o666 & ~_umask())   # as open() would have made it
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


#: summary.json's fields, in its order, with their labels in the printed summary table
SUMMARY = (
    ("scenario", "scenario"),
    ("plant", "plant"),
    ("rendezvous", "rendezvous"),
    ("time_s", "time to rendezvous, s"),
    ("sim_time_s", "simulated time, s"),
    ("final_distance_ft", "final distance, ft"),
    ("final_heading_error_deg", "final heading error, deg"),
    ("final_airspeed_error_fps", "final airspeed error, ft/s"),
    ("min_distance_ft", "minimum distance, ft"),
    ("steps", "steps"),
    ("wall_time_s", "wall time, s"),
    ("real_time_factor", "real-time factor"),
    ("error", "error"),
)
SUMMARY_FIELDS = tuple(key for key, _ in SUMMARY)


def summary_table(summary: dict) -> str:
    """The summary as the commands print it: one labelled line per field of
    :data:`SUMMARY`; ``rendezvous`` yes/no, no error ``none``, a missing figure ``-``."""
    def fmt(key, v):
        if key == "rendezvous":
            return "yes" if v else "no"
        if key == "error":
            return v or "none"
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.6g}"
        return str(v)
    width = max(len(label) for _, label in SUMMARY)
    return "\n".join(f"  {label:<{width}}  {fmt(key, summary[key])}" for key, label in SUMMARY)


def summary_dict(scenario: str, plant: str, rendezvous: bool, time_s, sim_time_s: float,
                 final: dict, steps: int, wall_time_s: float, error) -> dict:
    """The summary.json fields, in the note's units."""
    rtf = sim_time_s / wall_time_s if wall_time_s > 0 else None
    def opt(key, factor):
        v = final.get(key)
        return None if v is None or not math.isfinite(v) else v / factor
    return dict(zip(SUMMARY_FIELDS, (       # in the order of SUMMARY
        scenario, plant, bool(rendezvous), time_s, sim_time_s,
        opt("distance", FT), opt("heading_error", DEG), opt("airspeed_error", FPS),
        opt("min_distance", FT), steps, wall_time_s, rtf, error), strict=True))


def result_summary(scenario: str, plant: str, result) -> dict:
    """The summary fields of a :class:`cosim.case.Result` of ``scenario`` on ``plant``."""
    return summary_dict(scenario, plant, result.rendezvous, result.time, result.sim_time,
                        result.final, result.steps, result.wall_time, result.error)


#: How a run ended, as summary.json's ``ending`` says (its ``error`` gives the detail):
#: rendezvous declared, the stop time reached without it, an FMU failed, Ctrl-C.
ENDINGS = ("rendezvous", "stop time", "FMU failure", "interrupted")


def ending(rendezvous: bool, error: str | None) -> str:
    """The :data:`ENDINGS` entry of a run with ``rendezvous`` and ``error``."""
    if error and error.startswith("interrupted"):
        return "interrupted"
    if error:
        return "FMU failure"
    return "rendezvous" if rendezvous else "stop time"


def run_summary(name: str, plant: str, result) -> dict:
    """summary.json of one run: :func:`result_summary` and how the run ended
    (``ending``, kept out of :data:`SUMMARY_FIELDS` so that a sweep's cases.csv keeps its
    columns)."""
    summary = result_summary(name, plant, result)
    summary["ending"] = ending(result.rendezvous, result.error)
    return summary


def write_summary(path: Path, summary: dict) -> None:
    text = json.dumps(summary, indent=2) + "\n"
    with atomic_file(path) as fh:
        fh.write(text)


def _save(fig, path: Path) -> None:
    """``fig`` as a PNG at ``path``, written under a temporary name and renamed into
    place: an interrupted or failed save leaves no half-written image."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png", dpi=110)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


#: the recorded series :func:`plot_trajectory` and :func:`plot_controls` draw
PLOTTED = ("time", *(f"{who}.{name}" for who in ("receiver", "tanker")
                     for name in ("east", "north", "heading")),
           *(f"guidance.{name}" for name in ("rz_east", "rz_north", "heading_rate_cmd",
                                              "acceleration_cmd")))


def _series(columns: dict, name: str, factor: float = 1.0) -> list[float]:
    return [v / factor for v in columns.get(name, [])]


#: How the figures name each plant.
PLANT_LABELS = {"point-mass": "point mass", "jsbsim": "6-DOF (JSBSim f16 / 737)"}


@dataclass(frozen=True)
class RunLabel:
    """What a run's figures say about it: the title names the scenario and the plant,
    and the trajectory marks where rendezvous was declared (``rendezvous_s``, None if
    it was not)."""

    scenario: str
    plant: str
    rendezvous_s: float | None = None

    def __str__(self) -> str:
        return f"{self.scenario}, {PLANT_LABELS.get(self.plant, self.plant)}"


def run_label(summary: dict) -> RunLabel:
    """The :class:`RunLabel` of the run whose summary (:func:`run_summary`) is given."""
    return RunLabel(summary["scenario"], summary["plant"],
                    summary["time_s"] if summary["rendezvous"] else None)


def plot_trajectory(path: Path, columns: dict, title: str | RunLabel,
                    extra: dict | None = None) -> None:
    """Overhead view (east right, north up) as in the note's Figs. 2 and 4: receiver,
    tanker, predicted rendezvous points, start triangles pointing along the initial
    headings, and (with a :class:`RunLabel` of a run that reached it) the point where
    rendezvous was declared.  ``extra`` maps a label to (east_ft, north_ft) lists of
    more receiver tracks to overlay."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rendezvous_s = getattr(title, "rendezvous_s", None)
    fig, ax = plt.subplots(figsize=(8, 8))
    for who, colour in (("receiver", "tab:blue"), ("tanker", "tab:red")):
        e = _series(columns, f"{who}.east", FT)
        n = _series(columns, f"{who}.north", FT)
        if not e:
            continue
        ax.plot(e, n, color=colour, lw=1.5, label=who)
        psi = columns[f"{who}.heading"][0]
        ax.plot(e[0], n[0], marker=(3, 0, -math.degrees(psi)), ms=12, color=colour,
                ls="none", label=f"{who} start (along its heading)")
        if rendezvous_s is None:
            ax.plot(e[-1], n[-1], "o", color=colour, ms=4, label=f"{who} at the end")
    rz_e = _series(columns, "guidance.rz_east", FT)
    rz_n = _series(columns, "guidance.rz_north", FT)
    if rz_e:
        step = max(1, len(rz_e) // 200)
        ax.plot(rz_e[1::step], rz_n[1::step], ".", color="tab:green", ms=3,
                label="predicted rendezvous point")
    if rendezvous_s is not None and _series(columns, "receiver.east", FT):
        ax.plot(_series(columns, "receiver.east", FT)[-1],
                _series(columns, "receiver.north", FT)[-1], "*", color="k", ms=14,
                ls="none", label=f"rendezvous declared, t = {rendezvous_s:g} s")
    for label, (e, n) in (extra or {}).items():
        ax.plot(e, n, lw=1.2, ls="--", label=label)
    ax.set_xlabel("east, ft")
    ax.set_ylabel("north, ft")
    ax.set_title(str(title))
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_controls(path: Path, columns: dict, title: str | RunLabel, turn_rate_max_dps: float,
                  accel_max_fps2: float) -> None:
    """Turn-rate and acceleration commands with their limits (the note's Figs. 5-6)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = columns["time"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    a1.plot(t, _series(columns, "guidance.heading_rate_cmd", math.pi / 180.0), lw=1,
            label="guidance command")
    a2.plot(t, _series(columns, "guidance.acceleration_cmd", FPS2), lw=1, color="tab:orange",
            label="guidance command")
    for ax, lim, label in ((a1, turn_rate_max_dps, "turn-rate command, deg/s"),
                           (a2, accel_max_fps2, "acceleration command, ft/s$^2$")):
        for s in (-1, 1):
            ax.axhline(s * lim, color="k", ls=":", lw=1,
                       label=f"limit, +/-{lim:g}" if s == 1 else None)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    a2.set_xlabel("time, s")
    a1.set_title(str(title))
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
