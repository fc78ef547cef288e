"""The two phases of a Table 2 approach, by ablation: when the receiver joins the
tanker's flight path, and how long it then takes to close.

The note's square "converges onto the tanker's flight path" at about 295 s and meets at
453 s: 158 s of closing.  This script flies one or more scenarios (by default the
calibrated square, ``table2_square_calibrated``) with the in-process reference engine
(:func:`cosim.reference.simulate_in_process`, bit-identical to the FMU master), and for each
configuration of the guidance law reports

* the *join time*: :func:`calibrate.convergence_time`, the first time after the
  tanker's turn that the receiver is within 500 ft of the tanker's flown path with its
  ground track within 5 deg of the tanker's there;
* the *closing time*: time to rendezvous minus the join time;
* at the join: the range to the tanker, the receiver's airspeed excess over the
  tanker's, and the guidance mode.

The configurations are the deviations from the note's printed forms of
``tools/ablation.py`` (each reverted on its own, the same variants) and one-at-a-time
steps of the law's constants the note does not give (:data:`CONSTANT_STEPS`: the
stopping-distance bound rho, the look-ahead distance, the gain clamps, kappa, k and the
speed floor's time constant).  A measurement script: it asserts nothing.

    python tools/phases.py                                   # the calibrated square
    python tools/phases.py --scenarios table2_square table2_square_turn30 --markdown
    python tools/phases.py --plant jsbsim --only constants
    python tools/phases.py --configs baseline stopping_fraction=0.3 --json phases.json

``python tools/calibrate.py report`` prints these tables for the calibrated square on
both plants, with the other figures of docs/calibration.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ablation  # noqa: E402  (tools/ is not a package)
import calibrate  # noqa: E402

from cosim import reference, scenario  # noqa: E402
from cosim.units import FPS, FT  # noqa: E402

#: The note's square: join ("converges onto the tanker's flight path") and rendezvous, s.
NOTE_JOIN_S = calibrate.NOTE_CONVERGENCE_S
NOTE_TIME_S = calibrate.NOTE_TIMES_S["square"]

#: Constants of the law the note does not give: (label, GuidanceParams field, value in
#: the field's SI unit, the value in the note's units for the table).
CONSTANT_STEPS: tuple[tuple[str, str, float], ...] = (
    ("rho = 0.05", "stopping_fraction", 0.05),
    ("rho = 0.15", "stopping_fraction", 0.15),
    ("rho = 0.2", "stopping_fraction", 0.2),
    ("rho = 0.3", "stopping_fraction", 0.3),
    ("look-ahead 2,500 ft", "lookahead_distance", 2500.0 * FT),
    ("look-ahead 10,000 ft", "lookahead_distance", 10000.0 * FT),
    ("look-ahead 20,000 ft", "lookahead_distance", 20000.0 * FT),
    ("gain_min = 1.5", "gain_min", 1.5),
    ("gain_min = 3", "gain_min", 3.0),
    ("gain_max = 10", "gain_max", 10.0),
    ("gain_max = 200", "gain_max", 200.0),
    ("kappa = 0.5", "kappa", 0.5),
    ("kappa = 2", "kappa", 2.0),
    ("k = 1", "k", 1.0),
    ("k = 4", "k", 4.0),
    ("speed time constant 10 s", "speed_time_constant", 10.0),
    ("speed time constant 40 s", "speed_time_constant", 40.0),
)
#: The deviations flown by default (ablation.VARIANTS keys); the lagged baseline and
#: the all-printed variant are left out (the first is not a deviation, the second does
#: not meet), as are the variants that end far from the tanker in ablation.py's table.
DEVIATIONS = ("baseline", "abs_along_track", "signed_cubic", "no_lookahead",
              "no_gain_clamp", "printed_dpsi", "no_stopping_bound", "groundspeed_vt",
              "no_speed_floor", "euler_adaptation", "k_half", "signed_rate",
              "pn_latched", "no_turnback")
RECORD_HZ = calibrate.RECORD_HZ


@dataclasses.dataclass(frozen=True)
class Config:
    """One configuration of the law: an ablation variant and parameter replacements."""

    key: str
    label: str
    variant: str = "baseline"
    params: tuple = ()              #: ((GuidanceParams field, SI value), ...)


def configs(only: str | None = None) -> list[Config]:
    out = []
    if only in (None, "deviations"):
        out += [Config(k, ablation.VARIANT_BY_KEY[k].label, k) for k in DEVIATIONS]
    if only in (None, "constants"):
        if only == "constants":
            out.append(Config("baseline", "baseline"))
        out += [Config(f"{f}={v:g}", label, params=((f, v),))
                for label, f, v in CONSTANT_STEPS]
    return out


def join_figures(columns: dict, join_s: float) -> dict:
    """Range (ft), airspeed excess over the tanker (ft/s) and guidance mode at the join."""
    if not math.isfinite(join_s):
        return {"join_range_ft": math.nan, "join_excess_fps": math.nan, "join_mode": None}
    i = columns["time"].index(join_s)
    rng = math.hypot(columns["receiver.north"][i] - columns["tanker.north"][i],
                     columns["receiver.east"][i] - columns["tanker.east"][i])
    return {"join_range_ft": rng / FT,
            "join_excess_fps": (columns["receiver.airspeed"][i]
                                - columns["tanker.airspeed"][i]) / FPS,
            "join_mode": int(columns["guidance.mode"][i])}


def measure(name: str, cfg: Config, plant: str | None = None) -> dict:
    """Fly scenario ``name`` with configuration ``cfg``; the two phases."""
    wall0 = time.perf_counter()
    case = scenario.load(name).case
    if plant:
        case = dataclasses.replace(case, plant=plant)
    variant = ablation.VARIANT_BY_KEY[cfg.variant]
    params = {**variant.params, **dict(cfg.params)}
    if params:
        case.guidance = dataclasses.replace(case.guidance, **params)
    guidance, _ = ablation.guidance_class(variant)
    every = max(1, round(1.0 / (RECORD_HZ * case.step)))
    r = reference.simulate_in_process(case, record_every=every, guidance_factory=guidance)
    t = r.time if r.rendezvous else math.nan
    join = calibrate.convergence_time(r.columns, calibrate.maneuver_end(case))
    row = {"scenario": name, "plant": case.plant, "config": cfg.key, "label": cfg.label,
           "time_s": t, "join_s": join, "closing_s": t - join,
           "final_distance_ft": r.final["distance"] / FT}
    row.update(join_figures(r.columns, join))
    row["wall_time_s"] = time.perf_counter() - wall0
    return row


def _f(x, fmt="{:.1f}"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return fmt.format(x)


HEADERS = ("configuration", "rendezvous, s", "join, s", "closing, s",
           "range at join, ft", "speed excess at join, ft/s", "mode at join")


def rows_for(results: list[dict]) -> list[list[str]]:
    base = next((r for r in results if r["config"] == "baseline"), None)
    out = []
    for r in results:
        d = ""
        if base and r is not base and math.isfinite(r["join_s"]) and math.isfinite(
                base["join_s"]):
            d = f" ({r['join_s'] - base['join_s']:+.1f})"
        out.append([r["label"], _f(r["time_s"]), _f(r["join_s"]) + d, _f(r["closing_s"]),
                    _f(r["join_range_ft"], "{:,.0f}"), _f(r["join_excess_fps"]),
                    "-" if r["join_mode"] is None else str(r["join_mode"])])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=["table2_square_calibrated"],
                    help="shipped scenario names or paths (default: the calibrated square)")
    ap.add_argument("--plant", choices=("point-mass", "jsbsim"),
                    help="override the scenarios' plant")
    ap.add_argument("--only", choices=("deviations", "constants"),
                    help="only the printed-form reverts, or only the constants' steps")
    ap.add_argument("--configs", nargs="+", metavar="KEY",
                    help="only these configurations: " + ", ".join(c.key for c in configs()))
    ap.add_argument("--markdown", action="store_true", help="markdown tables")
    ap.add_argument("--json", metavar="PATH", help="write every row here")
    args = ap.parse_args(argv)
    chosen = configs(args.only)
    if args.configs:
        by_key = {c.key: c for c in configs()}
        unknown = [k for k in args.configs if k not in by_key]
        if unknown:
            ap.error(f"--configs: unknown {', '.join(unknown)}; known: {', '.join(by_key)}")
        chosen = [by_key[k] for k in args.configs]
    all_rows = []
    for name in args.scenarios:
        results = []
        for cfg in chosen:
            row = measure(name, cfg, args.plant)
            results.append(row)
            print(f"# {name} {cfg.key}: {_f(row['time_s'])} s, join {_f(row['join_s'])} s "
                  f"({row['wall_time_s']:.1f} s)", file=sys.stderr, flush=True)
        all_rows += results
        plant = results[0]["plant"]
        print(f"\n{'### ' if args.markdown else ''}{name} ({plant}); the note: join "
              f"~{NOTE_JOIN_S:.0f} s, rendezvous {NOTE_TIME_S:.0f} s, closing "
              f"{NOTE_TIME_S - NOTE_JOIN_S:.0f} s\n")
        print(ablation.table(list(HEADERS), rows_for(results), args.markdown))
    if args.json:
        Path(args.json).write_text(json.dumps(all_rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
