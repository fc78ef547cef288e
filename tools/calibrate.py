"""Calibrate the unknown tanker turn and wind stand-ins to the note's Table 2.

Each case of a calibration campaign (``cosim/campaigns/calibration*.toml``: the tanker
turn, the alternating airstreams and, in the ``calibration_turn30`` stages, the law's
stopping-distance bound varied, expanded by the project's own campaign code,
:class:`cosim.campaigns.campaign.Campaign`) is flown from the three Table 2 starts (the
receiver sections of the shipped ``table2_square``, ``table2_diamond`` and
``table2_circle`` scenarios) with the in-process reference engine
(:func:`cosim.reference.simulate_in_process`, bit-identical to the FMU path), 80 Hz, on the
campaign's plant (the point mass, or the 6-DOF plant where the campaign sets
``simulation.plant``).  Each gives the three times to rendezvous and, for the square,
the time the receiver converges onto the tanker's flight path
(:func:`convergence_time`), scored against the note (:func:`score`).  A measurement
script: it asserts nothing.

    python tools/calibrate.py run --campaign calibration_turn30_local --csv local.csv
    python tools/calibrate.py top coarse.csv local.csv --n 10
    python tools/calibrate.py write --campaign calibration_turn30_local --case 0
    python tools/calibrate.py sensitivity --campaign calibration_turn30_local --case 0 \
        --csv sens.csv
    python tools/calibrate.py report --write    # every figure of docs/calibration.md
    python tools/calibrate.py fig2                      # starts around Fig. 2's
    python tools/calibrate.py figure coarse.csv local.csv --sensitivity sens.csv

``run`` appends to ``--csv`` and skips the cases already in it (a stopped run resumes).
``write`` writes ``cosim/scenarios/{fig2,table2_*}_calibrated.toml`` from one case.
"""

from __future__ import annotations

import argparse
import copy
import csv
import math
import multiprocessing
import sys
import time
from pathlib import Path

import numpy as np

from cosim import reference, scenario
from cosim.campaigns import campaign as campaign_mod
from cosim.units import FT

#: The note's Table 2 times to rendezvous, s (Sec. VI.B), and its Fig. 5 transient
#: "at approximately 295 s, when the receiver converges onto the tanker's flight path".
NOTE_TIMES_S = {"square": 453.0, "diamond": 316.0, "circle": 496.0}
NOTE_CONVERGENCE_S = 295.0
#: The acceptance: each time within 10 %, the transient within 30 s.
TIME_TOLERANCE_ND = 0.10
CONVERGENCE_TOLERANCE_S = 30.0
STARTS = tuple(NOTE_TIMES_S)
#: What the calibration reached (docs/calibration.md), the bound tests/test_calibration.py
#: holds the shipped calibrated scenarios to: the worst normalised error (see
#: :func:`score`) within 1 on both plants, the acceptance (6-DOF 0.84, point mass 0.91).
ACHIEVED_WORST_ND = {"jsbsim": 1.0, "point-mass": 1.0}
#: The order the starts are flown in: the quickest first, as a start that misses ends the case.
FLY_ORDER = ("diamond", "square", "circle")
#: Convergence onto the tanker's flight path: within this distance of the path the
#: tanker has flown, with the ground track within this angle of the tanker's there.
PATH_DISTANCE_FT = 500.0
PATH_TRACK_DEG = 5.0
RECORD_HZ = 2.0            # the records the metrics are computed from

RESULT_FIELDS = ("case", *(f"{s}_time_s" for s in STARTS), "square_converge_s",
                 "objective_nd", "worst_nd", "met", "diamond_fastest", "cpu_s")


def table2_receivers() -> dict:
    """The receiver section of each shipped Table 2 scenario (the note's starts)."""
    return {s: scenario.read_toml(scenario.resolve(f"table2_{s}"), "scenario")["receiver"]
            for s in FLY_ORDER}


def convergence_time(columns: dict, after_s: float = 0.0,
                     distance_ft: float = PATH_DISTANCE_FT,
                     track_deg: float = PATH_TRACK_DEG) -> float:
    """First time after ``after_s`` that the receiver is within ``distance_ft`` of the
    path the tanker has flown so far (its recorded positions, joined by straight
    segments) with its ground track within ``track_deg`` of the tanker's on that
    segment; NaN if never.  ``columns``: a run's recorded series (SI)."""
    t = np.asarray(columns["time"])
    rn, re_ = np.asarray(columns["receiver.north"]), np.asarray(columns["receiver.east"])
    tn, te = np.asarray(columns["tanker.north"]), np.asarray(columns["tanker.east"])
    rtrack = np.arctan2(np.asarray(columns["receiver.v_east"]),
                        np.asarray(columns["receiver.v_north"]))
    # tanker path segments k: from sample k to k+1
    an, ae = tn[:-1], te[:-1]
    dn, de = tn[1:] - an, te[1:] - ae
    seg_len2 = np.maximum(dn * dn + de * de, 1e-12)
    ttrack = np.arctan2(de, dn)
    limit = distance_ft * FT
    cos_lim = math.cos(math.radians(track_deg))
    for j in np.nonzero(t > after_s)[0]:
        k = slice(0, max(j, 1))           # segments flown by time t[j]
        f = np.clip(((rn[j] - an[k]) * dn[k] + (re_[j] - ae[k]) * de[k]) / seg_len2[k], 0, 1)
        d2 = (rn[j] - an[k] - f * dn[k]) ** 2 + (re_[j] - ae[k] - f * de[k]) ** 2
        near = d2 <= limit * limit
        if near.any() and (np.cos(rtrack[j] - ttrack[k][near]) >= cos_lim).any():
            return float(t[j])
    return math.nan


def score(times: dict, converge_s: float) -> tuple[float, float]:
    """(objective, worst): the normalised errors are each time's error over 10 % of the
    note's and the convergence time's over 30 s; the objective is their sum of
    squares (infinite if a start does not reach rendezvous), the worst their largest
    magnitude (<= 1: the acceptance)."""
    errs = [(times[s] - NOTE_TIMES_S[s]) / (TIME_TOLERANCE_ND * NOTE_TIMES_S[s])
            for s in STARTS]
    errs.append((converge_s - NOTE_CONVERGENCE_S) / CONVERGENCE_TOLERANCE_S)
    if not all(math.isfinite(e) for e in errs):
        return math.inf, math.inf
    return sum(e * e for e in errs), max(abs(e) for e in errs)


def fly(data: dict, plant: str | None = None):
    """Fly one scenario dict in-process; returns (time or NaN, result, case)."""
    if plant:
        data = copy.deepcopy(data)
        data.setdefault("simulation", {})["plant"] = plant
    case = scenario.parse(data).case
    every = max(1, round(1.0 / (RECORD_HZ * case.step)))
    result = reference.simulate_in_process(case, record_every=every)
    return (result.time if result.rendezvous else math.nan), result, case


def maneuver_end(case) -> float:
    return max((seg.end for seg in case.flight_plan.segments), default=0.0)


def evaluate(data: dict) -> dict:
    """The three Table 2 starts flown with ``data``'s tanker, wind and settings."""
    cpu0 = time.process_time()
    row = {}
    times = {}
    converge = math.nan
    for s, rec in table2_receivers().items():
        if times and not all(math.isfinite(t) for t in times.values()):
            times[s] = math.nan         # a start missed already: no match, skip the rest
            continue
        d = copy.deepcopy(data)
        d["receiver"] = copy.deepcopy(rec)
        t, result, case = fly(d)
        times[s] = t
        if s == "square" and math.isfinite(t):
            converge = convergence_time(result.columns, maneuver_end(case))
    row.update({f"{s}_time_s": times[s] for s in STARTS})
    row["square_converge_s"] = converge
    row["objective_nd"], row["worst_nd"] = score(times, converge)
    row["met"] = all(math.isfinite(t) for t in times.values())
    row["diamond_fastest"] = row["met"] and times["diamond"] < min(times["square"],
                                                                   times["circle"])
    row["cpu_s"] = time.process_time() - cpu0
    return row


def _case_task(task) -> dict:
    camp_name, index = task
    spec = campaign_mod.load(camp_name).case(index)
    row = {"case": index, **spec.inputs}
    try:
        row.update(evaluate(spec.scenario))
    except Exception as exc:                      # a measurement: report and go on
        row.update(met=False, objective_nd=math.inf, worst_nd=math.inf,
                   error=f"{type(exc).__name__}: {exc}")
    return row


def read_rows(paths) -> list[dict]:
    rows = []
    for p in paths:
        with open(p, newline="") as fh:
            for r in csv.DictReader(fh):
                out = {}
                for k, v in r.items():
                    try:
                        out[k] = float(v)
                    except (TypeError, ValueError):
                        out[k] = v
                out["source"] = str(p)
                rows.append(out)
    return rows


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 10 else f"{v:.1f}"
    return str(v)


def cmd_run(args) -> int:
    camp = campaign_mod.load(args.campaign)
    cases = range(camp.n_cases) if args.cases is None else args.cases
    if cases and not (0 <= min(cases) and max(cases) < camp.n_cases):
        raise SystemExit(f"--cases: {cases.start}-{cases.stop - 1} is out of range: the "
                         f"campaign '{camp.name}' has cases 0-{camp.n_cases - 1}")
    done = set()
    csv_path = Path(args.csv)
    if csv_path.is_file():
        done = {int(r["case"]) for r in read_rows([csv_path])}
    todo = [(args.campaign, i) for i in cases if i not in done]
    fields = ["case", *camp.keys, *RESULT_FIELDS[1:], "error"]
    print(f"{camp.name}: {camp.n_cases} cases, {len(done)} done, {len(todo)} to run on "
          f"{args.processes} process(es)", flush=True)
    new = not csv_path.is_file()
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    best = math.inf
    with open(csv_path, "a", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        if new:
            writer.writeheader()
        pool = (multiprocessing.get_context("spawn").Pool(args.processes)
                if args.processes > 1 else None)
        it = pool.imap_unordered(_case_task, todo) if pool else map(_case_task, todo)
        for n, row in enumerate(it, 1):
            writer.writerow(row)
            fh.flush()
            best = min(best, row["objective_nd"])
            el = time.perf_counter() - wall0
            print(f"[{n}/{len(todo)}, {el:.0f} s, ~{el / n * (len(todo) - n):.0f} s left] "
                  f"case {row['case']}: " + " / ".join(
                      _fmt(row.get(f'{s}_time_s')) for s in STARTS)
                  + f" s, converge {_fmt(row.get('square_converge_s'))} s, objective "
                  f"{_fmt(row['objective_nd'])} (best {_fmt(best)})"
                  + (f" {row['error']}" if row.get("error") else ""), flush=True)
        if pool:
            pool.close()
            pool.join()
    return 0


def cmd_top(args) -> int:
    rows = [r for r in read_rows(args.csv) if isinstance(r.get("objective_nd"), float)]
    rows.sort(key=lambda r: r["objective_nd"])
    keys = [k for k in rows[0] if "." in k] if rows else []
    met = sum(1 for r in rows if r.get("met") == "True")
    acc = sum(1 for r in rows if r["worst_nd"] <= 1.0)
    fastest = sum(1 for r in rows if r.get("diamond_fastest") == "True")
    print(f"{len(rows)} cases: {met} reach rendezvous from all three starts, "
          f"{fastest} with the diamond fastest, {acc} within the acceptance (worst <= 1)")
    print("  ".join(["source", "case", *[k.split(".")[-1] for k in keys], "square",
                     "diamond", "circle", "converge", "objective", "worst"]))
    for r in rows[:args.n]:
        print("  ".join([Path(r["source"]).stem, str(int(r["case"])),
                         *[_fmt(r[k]) for k in keys],
                         *[_fmt(r[f"{s}_time_s"]) for s in STARTS],
                         _fmt(r["square_converge_s"]), _fmt(r["objective_nd"]),
                         _fmt(r["worst_nd"])]))
    return 0


# --- the calibrated scenario files ----------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)          # in full: the file flies exactly as the campaign case
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v)


_DESCRIBE = {
    "tanker.maneuver[0].turn_rate_dps": "tanker turn rate, deg/s (+ = right)",
    "tanker.maneuver[0].start_s": "tanker turn start, s",
    "tanker.maneuver[0].duration_s": "tanker turn duration, s",
}


def write_scenarios(camp, index: int, out_dir: Path) -> list[Path]:
    """``{fig2,table2_*}_calibrated.toml`` in ``out_dir`` from case ``index``."""
    spec = camp.case(index)
    data = spec.scenario
    turn = data["tanker"]["maneuver"][0]
    change = turn["turn_rate_dps"] * turn["duration_s"]
    params = "\n".join(f"#   {k} = {v:.6g}" for k, v in spec.inputs.items())
    paths = []
    for name in ("fig2", *(f"table2_{s}" for s in STARTS)):
        src = scenario.read_toml(scenario.resolve(name), "scenario")
        title = src["name"]
        d = copy.deepcopy(data)
        d["receiver"] = src["receiver"]
        d["simulation"] = dict(src["simulation"])
        if "plant" in data.get("simulation", {}):     # the plant the calibration flew
            d["simulation"]["plant"] = data["simulation"]["plant"]
        lines = [
            f"# {title}, calibrated (docs/calibration.md).",
            f"# The receiver's start is the note's, as in {name}.toml.  The tanker turn, the",
            "# wind and the law's constants set below are those of the calibration: case "
            f"{index} of",
            f"# the campaign '{camp.name}' (cosim/campaigns/{Path(camp.source).name}), "
            "whose varied values are:",
            params,
            "# written by `python tools/calibrate.py write --campaign "
            f"{Path(camp.source).stem} --case {index}`.",
            f'name = {_toml_value(title + ", calibrated")}',
            "",
            "[simulation]",
        ]
        lines += [f"{k} = {_toml_value(v)}" for k, v in d["simulation"].items()]
        lines += ["", "[receiver]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in d["receiver"].items()]
        lines += ["", "[tanker]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in d["tanker"].items() if k != "maneuver"]
        lines += ["", f"# a {abs(change):.1f} deg {'right' if change > 0 else 'left'} turn",
                  "[[tanker.maneuver]]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in turn.items()]
        lines += ["", "# alternating north/south airstreams (plant_models.wind.airstream_table),",
                  "# linear between breakpoints, constant beyond", "[wind]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in d["wind"].items()]
        for sec in ("guidance", "rendezvous"):
            if sec in d:
                lines += ["", f"[{sec}]"] + [f"{k} = {_toml_value(v)}" for k, v in d[sec].items()]
        path = out_dir / f"{name}_calibrated.toml"
        path.write_text("\n".join(lines) + "\n")
        scenario.load(path)        # it must be a valid scenario
        paths.append(path)
    return paths


def cmd_write(args) -> int:
    camp = campaign_mod.load(args.campaign)
    for p in write_scenarios(camp, args.case, Path(args.out)):
        print(f"wrote {p}")
    return 0


# --- the calibrated scenarios: times, joins and pins -----------------------------------
#: The shipped calibrated scenarios (``{name}_calibrated.toml``) and the plants reported.
CALIBRATED = ("fig2", *(f"table2_{s}" for s in STARTS))
PLANTS = ("jsbsim", "point-mass")
#: The calibrated scenarios' figures on both plants, as `report --write` measured them:
#: the numbers docs/calibration.md quotes and tests/test_calibration.py holds them to.
PINS_PATH = Path(__file__).resolve().parents[1] / "docs" / "calibration_data" / "calibrated.json"
#: The campaign and case the calibrated scenarios are written from (`write`).
CALIBRATED_CAMPAIGN = "calibration_turn30_local"
CALIBRATED_CASE = 0


def fly_calibrated(name: str, plant: str) -> dict:
    """One shipped calibrated scenario on ``plant``: its figures in the note's units."""
    import dataclasses
    case = dataclasses.replace(scenario.load(f"{name}_calibrated").case, plant=plant)
    every = max(1, round(1.0 / (RECORD_HZ * case.step)))
    r = reference.simulate_in_process(case, record_every=every)
    f = r.final
    return {"rendezvous": r.rendezvous, "time_s": r.time if r.rendezvous else math.nan,
            "join_s": convergence_time(r.columns, maneuver_end(case)),
            # the same condition at any time, the tanker's turn included
            "join_any_s": convergence_time(r.columns),
            "final_distance_ft": f["distance"] / FT,
            "heading_error_deg": math.degrees(f["heading_error"]),
            "airspeed_error_fps": f["airspeed_error"] / FT}


def measure_calibrated(plants=PLANTS) -> dict:
    """{plant: {scenario: figures}} for every shipped calibrated scenario."""
    out = {}
    for plant in plants:
        out[plant] = {}
        for name in CALIBRATED:
            out[plant][name] = fly_calibrated(name, plant)
            print(f"# {name}_calibrated, {plant}: {_fmt(out[plant][name]['time_s'])} s, "
                  f"join {_fmt(out[plant][name]['join_s'])} s", file=sys.stderr, flush=True)
    return out


def calibrated_table(figs: dict) -> str:
    """The docs' result table: each start on both plants against the note."""
    head = ("| start | note, s | 6-DOF, s | vs note | point mass, s | vs note | join onto "
            "the tanker's path, s: 6-DOF / point mass | final distance, ft (6-DOF / "
            "point mass) | heading error, deg | airspeed error, ft/s |\n|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    six, pm = figs["jsbsim"], figs["point-mass"]
    for name in CALIBRATED:
        s = name.split("_")[-1]
        note = NOTE_TIMES_S.get(s)

        def rel(t):
            return f"{100 * (t / note - 1):+.1f}%" if note and math.isfinite(t) else ""
        a, b = six[name], pm[name]
        lines.append(
            f"| {'Fig. 2' if s == 'fig2' else 'Table 2, ' + s} | {note or ''} | "
            f"**{a['time_s']:.1f}** | {rel(a['time_s'])} | {b['time_s']:.1f} | "
            f"{rel(b['time_s'])} | {_fmt(a['join_s'])} / {_fmt(b['join_s'])} | "
            f"{a['final_distance_ft']:.2g} / {b['final_distance_ft']:.2g} | "
            f"{a['heading_error_deg']:.2g} / {b['heading_error_deg']:.2g} | "
            f"{a['airspeed_error_fps']:.2g} / {b['airspeed_error_fps']:.2g} |")
    for plant, figs_p in (("6-DOF", six), ("point mass", pm)):
        times = {s: figs_p[f"table2_{s}"]["time_s"] for s in STARTS}
        obj, worst = score(times, figs_p["table2_square"]["join_s"])
        lines.append(f"\n{plant}: objective {obj:.2f}, worst normalised error {worst:.2f}, "
                     f"diamond fastest: "
                     f"{'yes' if times['diamond'] < min(times['square'], times['circle']) else 'no'}")
    return "\n".join(lines)


# --- the assumptions where the note is silent -------------------------------------------
def fly_starts(data: dict) -> dict:
    """{start: (time or NaN, Result, Case)}: the three Table 2 starts flown with
    ``data``'s tanker, wind and settings (every start, even after a miss)."""
    out = {}
    for s, rec in table2_receivers().items():
        d = copy.deepcopy(data)
        d["receiver"] = copy.deepcopy(rec)
        out[s] = fly(d)
    return out


def _first_within(result, distance_ft: float) -> float:
    c = result.columns
    for t, rn, re_, tn, te in zip(c["time"], c["receiver.north"], c["receiver.east"],
                                  c["tanker.north"], c["tanker.east"]):
        if math.hypot(rn - tn, re_ - te) <= distance_ft * FT:
            return t
    return math.nan


def _split_turn(data: dict, straight_s: float) -> dict:
    """The same heading change in two equal turns with ``straight_s`` of straight
    flight between them."""
    d = copy.deepcopy(data)
    turn = d["tanker"]["maneuver"][0]
    half = 0.5 * turn["duration_s"]
    first = dict(turn, duration_s=half)
    second = dict(turn, start_s=turn["start_s"] + half + straight_s, duration_s=half)
    d["tanker"]["maneuver"] = [first, second]
    return d


def assumptions(camp_name: str, index: int) -> list[tuple[str, dict]]:
    """(what is assumed otherwise, {start: time, "join": join time}) for each of the
    assumptions where the note is silent, on the campaign case's plant."""
    camp = campaign_mod.load(camp_name)
    spec = camp.case(index)
    values = {**camp.fixed, **spec.inputs}

    def with_values(**changes):
        d = copy.deepcopy(camp.base)
        campaign_mod.apply(d, {**values, **changes})
        return d

    def row(label, flown, times=None):
        t = {s: flown[s][0] for s in STARTS} if times is None else times
        sq = flown["square"]
        join = convergence_time(sq[1].columns, maneuver_end(sq[2]))
        print(f"# {label}: " + " / ".join(_fmt(t[s]) for s in STARTS), file=sys.stderr,
              flush=True)
        return label, {**t, "join": join}

    rows = []
    base = fly_starts(spec.scenario)
    rows.append(row("as calibrated", base))
    hold = base["square"][2].hold_time
    rows.append(row(f"time at the start of the final {hold:.0f} s hold (not at the "
                    "declaration)", base, {s: base[s][0] - hold for s in STARTS}))
    for ft in (100.0, 19.0):
        rows.append(row(f"time of first coming within {ft:.0f} ft", base,
                        {s: _first_within(base[s][1], ft) for s in STARTS}))
    gate = copy.deepcopy(spec.scenario)
    for ft, label in ((1e7, "no range gate (the note's closure rule alone)"),
                      (1000.0, "a 1,000 ft range gate")):
        gate.setdefault("rendezvous", {})["range_max_ft"] = ft
        rows.append(row(label, fly_starts(gate)))
    calm = copy.deepcopy(spec.scenario)
    calm["wind"] = {}
    rows.append(row("calm (no wind)", fly_starts(calm)))
    first = copy.deepcopy(spec.scenario)
    first["wind"] = scenario.read_toml(scenario.resolve("table2_square"), "scenario")["wind"]
    rows.append(row("the uncalibrated stand-in wind (+-40 ft/s triangle, table2_*.toml)",
                    fly_starts(first)))
    for shape in (0.0, 1.0):
        rows.append(row(f"wind shape {shape:g} ({'triangle' if shape == 0 else 'near-square'}"
                        " airstreams)", fly_starts(with_values(**{"wind.shape_nd": shape}))))
    rows.append(row("no uniform part (equal north and south airstreams)",
                    fly_starts(with_values(**{"wind.uniform_north_fps": 0.0}))))
    rows.append(row("the turn in two halves, 60 s straight between",
                    fly_starts(_split_turn(spec.scenario, 60.0))))
    return rows


def row_permutations(times: dict, join: float) -> list[tuple[str, float, float]]:
    """(assignment, objective, worst) of the note's three times to the three starts in
    every order: what the row-to-symbol inference is worth."""
    import itertools
    note = [NOTE_TIMES_S[s] for s in STARTS]
    out = []
    for perm in itertools.permutations(range(3)):
        assigned = dict(zip(STARTS, (note[i] for i in perm)))
        errs = [(times[s] - assigned[s]) / (TIME_TOLERANCE_ND * assigned[s]) for s in STARTS]
        errs.append((join - NOTE_CONVERGENCE_S) / CONVERGENCE_TOLERANCE_S)
        label = ", ".join(f"{s} {assigned[s]:.0f} s" for s in STARTS)
        out.append((label, sum(e * e for e in errs), max(abs(e) for e in errs)))
    return out


def assumptions_table(rows) -> str:
    base = rows[0][1]
    lines = ["| assumed instead | square, s | diamond, s | circle, s | square's join, s |",
             "|---|---|---|---|---|"]
    for label, r in rows:
        cells = []
        for k in (*STARTS, "join"):
            v = r[k]
            d = "" if r is base or not math.isfinite(v) else f" ({v - base[k]:+.1f})"
            cells.append(_fmt(v) + d)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cmd_report(args) -> int:
    """Every figure of docs/calibration.md's result sections, from the shipped files."""
    import json
    parts = set(args.parts)
    if "times" in parts:
        figs = measure_calibrated()
        print("## The calibrated scenarios\n")
        print(calibrated_table(figs))
        six = figs["jsbsim"]
        print("\n## The note's times assigned to the starts in every order (6-DOF)\n")
        print("| assignment | objective | worst |\n|---|---|---|")
        times = {s: six[f"table2_{s}"]["time_s"] for s in STARTS}
        for label, obj, worst in row_permutations(times, six["table2_square"]["join_s"]):
            print(f"| {label} | {obj:.2f} | {worst:.2f} |")
        if args.write:
            PINS_PATH.write_text(json.dumps(figs, indent=1, sort_keys=True) + "\n")
            print(f"\nwrote {PINS_PATH}", file=sys.stderr)
    if "assumptions" in parts:
        print(f"\n## The assumptions ({args.campaign} case {args.case})\n")
        print(assumptions_table(assumptions(args.campaign, args.case)))
    if "phases" in parts:
        import phases
        for plant in PLANTS:
            results = [phases.measure("table2_square_calibrated", cfg, plant)
                       for cfg in phases.configs()]
            print(f"\n## The square's phases by ablation ({plant})\n")
            print(phases.ablation.table(list(phases.HEADERS), phases.rows_for(results),
                                        True))
    return 0


# --- sensitivity ----------------------------------------------------------------------
#: One-at-a-time perturbations around the calibrated point: key -> steps (the key's unit).
SENSITIVITY = {
    "receiver.north_ft": (-1000.0, 1000.0),
    "receiver.east_ft": (-1000.0, 1000.0),
    "receiver.heading_deg": (-1.0, 1.0),
    "tanker.maneuver[0].start_s": (-2.0, 2.0),
    "tanker.maneuver[0].turn_rate_dps": (-0.05, 0.05),
    "tanker.maneuver[0].duration_s": (-5.0, 5.0),
    "wind.airstream_fps": (-4.0, 4.0),
    "wind.wavelength_ft": (-10000.0, 10000.0),
    "wind.phase_deg": (-10.0, 10.0),
    "wind.shape_nd": (-0.1, 0.1),
    "wind.uniform_north_fps": (-2.0, 2.0),
    "guidance.stopping_fraction": (-0.02, 0.02),
}


def _sens_task(task) -> dict:
    camp_name, index, key, step = task
    camp = campaign_mod.load(camp_name)
    spec = camp.case(index)
    values = dict(camp.fixed)
    values.update(spec.inputs)
    cpu0 = time.process_time()
    row = {"key": key, "step": step}
    if key.startswith("receiver."):
        # the receiver's start moves: each Table 2 start by the step
        field = key.split(".", 1)[1]
        times = {}
        conv = math.nan
        for s, rec in table2_receivers().items():
            d = copy.deepcopy(spec.scenario)
            d["receiver"] = copy.deepcopy(rec)
            d["receiver"][field] = rec[field] + step
            t, result, case = fly(d)
            times[s] = t
            if s == "square" and math.isfinite(t):
                conv = convergence_time(result.columns, maneuver_end(case))
        row.update({f"{s}_time_s": times[s] for s in STARTS}, square_converge_s=conv)
        row["objective_nd"], row["worst_nd"] = score(times, conv)
    else:
        if key in spec.inputs:
            values[key] = values[key] + step
        else:
            values[key] = float(camp_mod_get(spec.scenario, key)) + step
        data = copy.deepcopy(camp.base)
        try:
            campaign_mod.apply(data, values)
        except campaign_mod.CampaignError as exc:     # a step out of the key's range
            row.update(met=False, objective_nd=math.nan, worst_nd=math.nan, error=str(exc))
            return row
        row.update(evaluate(data))
    row["cpu_s"] = time.process_time() - cpu0
    return row


def camp_mod_get(data: dict, key: str):
    node = data
    for tok in campaign_mod.parse_path(key):
        node = node[tok] if not isinstance(tok, str) else node.get(tok, 0.0)
    return node


def cmd_sensitivity(args) -> int:
    tasks = [(args.campaign, args.case, "", 0.0)]
    camp = campaign_mod.load(args.campaign)
    spec = camp.case(args.case)
    # a key of the law only where the campaign moves it (elsewhere it is the default)
    tasks += [(args.campaign, args.case, k, s) for k, steps in SENSITIVITY.items()
              for s in steps if not k.startswith("guidance.") or k in spec.inputs]
    fields = ["key", "step", *RESULT_FIELDS[1:], "error"]
    pool = (multiprocessing.get_context("spawn").Pool(args.processes)
            if args.processes > 1 else None)
    with open(args.csv, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        first = tasks[0]
        base_row = _case_task((first[0], first[1]))
        base_row.update(key="(calibrated)", step=0.0)
        writer.writerow(base_row)
        print("calibrated: " + " / ".join(_fmt(base_row[f'{s}_time_s']) for s in STARTS)
              + f" s, converge {_fmt(base_row['square_converge_s'])} s", flush=True)
        it = pool.imap(_sens_task, tasks[1:]) if pool else map(_sens_task, tasks[1:])
        for row in it:
            writer.writerow(row)
            fh.flush()
            print(f"{row['key']} {row['step']:+g}: " + " / ".join(
                _fmt(row.get(f'{s}_time_s')) for s in STARTS)
                + f" s, converge {_fmt(row.get('square_converge_s'))} s", flush=True)
    if pool:
        pool.close()
        pool.join()
    return 0


# --- the Fig. 2 start: "about 6.5 n mile west-northwest" -----------------------------
def cmd_fig2(args) -> int:
    """The calibrated tanker and wind flown from starts around the note's Fig. 2 start:
    6.5 nmi +- 0.5 at the bearings of the west-northwest sector (292.5 +- 11.25 deg),
    placed by the campaign's polar keys (receiver.range_nmi, receiver.bearing_deg)."""
    base = scenario.read_toml(scenario.resolve(args.scenario), "scenario")
    rec = base["receiver"]
    rng0 = math.hypot(rec["north_ft"], rec["east_ft"]) / campaign_mod.NMI_FT
    brg0 = math.degrees(math.atan2(rec["east_ft"], rec["north_ft"])) % 360.0
    print(f"{args.scenario}: the receiver starts {rng0:.2f} nmi from the tanker at "
          f"bearing {brg0:.1f} deg (west-northwest: 281.25-303.75 deg)")
    print("range_nmi  bearing_deg  time_s  final_distance_ft  converge_s")
    for rng in (6.0, 6.5, 7.0):
        for brg in (281.25, 292.5, 303.75):
            d = copy.deepcopy(base)
            campaign_mod.apply(d, {"receiver.range_nmi": rng, "receiver.bearing_deg": brg})
            t, result, case = fly(d, args.plant)
            conv = convergence_time(result.columns, maneuver_end(case))
            print(f"{rng:9.2f}  {brg:11.2f}  {_fmt(t):>6}  "
                  f"{result.final['distance'] / FT:17.3f}  {_fmt(conv):>10}", flush=True)
    return 0


# --- figures ----------------------------------------------------------------------------
def cmd_figure(args) -> int:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(args.out)
    rows = [r for r in read_rows(args.csv)
            if isinstance(r.get("square_time_s"), float)
            and all(math.isfinite(r[f"{s}_time_s"]) for s in STARTS)]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    for ax, (x, y) in zip(axes, (("square", "diamond"), ("square", "circle"))):
        for src, marker in zip([Path(p).stem for p in args.csv], "oDsv"):
            pts = [r for r in rows if Path(r["source"]).stem == src]
            sc = ax.scatter([r[f"{x}_time_s"] for r in pts], [r[f"{y}_time_s"] for r in pts],
                            c=[r["square_converge_s"] for r in pts], cmap="viridis",
                            vmin=150, vmax=400, s=14 if marker == "o" else 18,
                            marker=marker, label=f"{src} ({len(pts)} cases)")
        nx, ny = NOTE_TIMES_S[x], NOTE_TIMES_S[y]
        ax.add_patch(plt.Rectangle((0.9 * nx, 0.9 * ny), 0.2 * nx, 0.2 * ny, fill=False,
                                   ec="red", lw=1.5, label="note +-10 %"))
        ax.plot([nx], [ny], "r*", ms=14, label="note")
        for label, key, mk in (("today", "today", "ks"), ("calibrated", "calibrated", "r^")):
            pt = getattr(args, key)
            if pt:
                v = dict(zip(STARTS, pt))
                ax.plot([v[x]], [v[y]], mk, ms=9, mfc="none", mew=2, label=label)
        ax.set_xlabel(f"{x}: time to rendezvous, s")
        ax.set_ylabel(f"{y}: time to rendezvous, s")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper left")
    fig.colorbar(sc, ax=axes, label="square: convergence onto the tanker path, s")
    fig.suptitle("Calibration cases that reach rendezvous from all three Table 2 starts "
                 f"({args.plant_label})")
    fig.savefig(out / "calibration_cases.png", dpi=110, bbox_inches="tight")
    print(f"wrote {out / 'calibration_cases.png'}")

    if args.sensitivity:
        sens = read_rows([args.sensitivity])
        base = next(r for r in sens if r["key"] == "(calibrated)")
        keys = list(dict.fromkeys(r["key"] for r in sens if r["key"] != "(calibrated)"))
        fig, ax = plt.subplots(figsize=(10, 5))
        width = 0.13
        for j, s in enumerate([*STARTS, "converge"]):
            col = f"{s}_time_s" if s != "converge" else "square_converge_s"
            for sign, hatch in ((-1, ""), (1, "//")):
                vals = []
                for k in keys:
                    r = next((r for r in sens if r["key"] == k and r["step"] * sign > 0), None)
                    v = r[col] - base[col] if r and isinstance(r[col], float) else math.nan
                    vals.append(v if math.isfinite(v) else 0.0)
                xs = [i + (2 * j + (sign > 0) - 3.5) * width for i in range(len(keys))]
                ax.bar(xs, vals, width, color=f"C{j}", hatch=hatch,
                       label=f"{s}, step {'+' if sign > 0 else '-'}")
        steps = {k: max(abs(r["step"]) for r in sens if r["key"] == k) for k in keys}
        ax.set_xticks(range(len(keys)))
        ax.set_xticklabels([f"{k.split('.')[-1]}\n+-{steps[k]:g}" for k in keys],
                           fontsize=7, rotation=30)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_ylabel("change from the calibrated point, s")
        ax.set_title(f"Sensitivity around the calibrated point ({args.plant_label}): "
                     "one key at a time")
        ax.legend(fontsize=7, ncol=4)
        ax.grid(axis="y", alpha=0.3)
        fig.savefig(out / "calibration_sensitivity.png", dpi=110, bbox_inches="tight")
        print(f"wrote {out / 'calibration_sensitivity.png'}")

    if args.tracks:
        fig, ax = plt.subplots(figsize=(7, 6))
        for j, s in enumerate(STARTS):
            _, res, _ = fly(scenario.read_toml(scenario.resolve(f"table2_{s}_calibrated"),
                                               "scenario"))
            c = res.columns
            ax.plot([e / FT / 1000 for e in c["receiver.east"]],
                    [n / FT / 1000 for n in c["receiver.north"]], f"C{j}",
                    label=f"{s} (receiver, {res.time:.0f} s)")
            ax.plot([e / FT / 1000 for e in c["tanker.east"]],
                    [n / FT / 1000 for n in c["tanker.north"]], "k", lw=0.8,
                    label="tanker" if j == 0 else None)
            ax.plot([c["receiver.east"][0] / FT / 1000], [c["receiver.north"][0] / FT / 1000],
                    f"C{j}o")
        ax.set_xlabel("east, 1,000 ft")
        ax.set_ylabel("north, 1,000 ft")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"Calibrated Table 2 tracks ({args.plant_label}), as the note's Fig. 4")
        fig.savefig(out / "calibration_tracks.png", dpi=110, bbox_inches="tight")
        print(f"wrote {out / 'calibration_tracks.png'}")
    return 0


def _case_range(text: str) -> range:
    """'17' or '0-99' (both included) -> the case numbers."""
    lo, _, hi = text.partition("-")
    try:
        return range(int(lo), int(hi or lo) + 1)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a case number or a range a-b") from None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("run", help="fly a calibration campaign's cases from the three starts")
    p.add_argument("--campaign", default="calibration")
    p.add_argument("--cases", type=_case_range, metavar="A[-B]",
                   help="a case or a range a-b (both included); default all")
    p.add_argument("--processes", type=int, default=1)
    p.add_argument("--csv", required=True)
    p = sub.add_parser("top", help="the best cases of earlier runs")
    p.add_argument("csv", nargs="+")
    p.add_argument("--n", type=int, default=10)
    p = sub.add_parser("write", help="write the calibrated scenario files from one case")
    p.add_argument("--campaign", required=True)
    p.add_argument("--case", type=int, required=True)
    p.add_argument("--out", default=str(scenario.SCENARIO_DIR))
    p = sub.add_parser("sensitivity", help="one-at-a-time perturbations around one case")
    p.add_argument("--campaign", required=True)
    p.add_argument("--case", type=int, required=True)
    p.add_argument("--processes", type=int, default=1)
    p.add_argument("--csv", required=True)
    p = sub.add_parser("report", help="the figures of docs/calibration.md from the shipped "
                                      "calibrated scenarios (and the pins the tests hold)")
    p.add_argument("--parts", nargs="+", choices=("times", "assumptions", "phases"),
                   default=["times", "assumptions", "phases"])
    p.add_argument("--campaign", default=CALIBRATED_CAMPAIGN)
    p.add_argument("--case", type=int, default=CALIBRATED_CASE)
    p.add_argument("--write", action="store_true",
                   help=f"write the calibrated figures to {PINS_PATH.name}")
    p = sub.add_parser("fig2", help="the calibrated stand-ins from starts around Fig. 2's")
    p.add_argument("--scenario", default="fig2_calibrated")
    p.add_argument("--plant", choices=("point-mass", "jsbsim"))
    p = sub.add_parser("figure", help="the figures of docs/calibration.md")
    p.add_argument("csv", nargs="+", help="the run CSVs")
    p.add_argument("--sensitivity", help="the sensitivity CSV")
    p.add_argument("--today", type=float, nargs=3, metavar=("SQUARE", "DIAMOND", "CIRCLE"))
    p.add_argument("--calibrated", type=float, nargs=3,
                   metavar=("SQUARE", "DIAMOND", "CIRCLE"))
    p.add_argument("--tracks", action="store_true", help="also the calibrated tracks")
    p.add_argument("--plant-label", default="6-DOF",
                   help="the plant the runs flew, for the titles (default 6-DOF)")
    p.add_argument("--out", default="docs")
    args = ap.parse_args(argv)
    return {"run": cmd_run, "top": cmd_top, "write": cmd_write,
            "sensitivity": cmd_sensitivity, "fig2": cmd_fig2, "figure": cmd_figure,
            "report": cmd_report}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())
