"""Run chosen cases of a campaign (default: the shipped envelope) in-process.

The cases are expanded by the project's own campaign code
(:meth:`cosim.campaigns.campaign.Campaign.case`: the same scenario dicts
``rendezvous sweep`` runs) and flown with the in-process reference engine
(:func:`cosim.reference.simulate`, bit-identical to the FMU path and about 4x
cheaper), on 1 or more processes.  Prints one line per case as it finishes, then the
campaign statistics of the cases run.  A measurement script: it asserts nothing.

    python tools/envelope_cases.py --cases 55 107                # two cases
    python tools/envelope_cases.py --cases 0-99 --turnback off   # the law alone
    python tools/envelope_cases.py --all --processes 2 --csv /tmp/envelope_on.csv
    python tools/envelope_cases.py --from-csv /tmp/envelope_off.csv --slower-than 2000

``--turnback on|off`` sets ``guidance.turnback`` in every case (the turn-back
addition, guidance_fmu/turnback.py); ``scenario`` (the default) leaves the campaign's
own setting, i.e. the guidance default.  ``--from-csv`` takes the cases from an
earlier ``--csv`` (with ``--slower-than``: those slower than that, or not met).
"""

from __future__ import annotations

import argparse
import csv
import math
import multiprocessing
import sys
import time
import tomllib

from cosim import reference, report, scenario
from cosim.campaigns import campaign as campaign_mod
from cosim.campaigns import report as campaign_report
from guidance_fmu import MODE_TURN_BACK

#: One row per case: the campaign's varied inputs, then these.
RESULT_FIELDS = ("case", "rendezvous", "time_s", "final_distance_ft",
                 "final_heading_error_deg", "final_airspeed_error_fps", "min_distance_ft",
                 "turnback_s", "wall_time_s", "error")


def parse_cases(tokens: list[str], n_cases: int) -> list[int]:
    """'55', '0-99' -> case indices, checked against the campaign's size."""
    out = []
    for tok in tokens:
        lo, _, hi = tok.partition("-")
        try:
            a, b = int(lo), int(hi or lo)
        except ValueError:
            raise SystemExit(f"--cases: {tok!r} is not a case number or a range a-b") from None
        if not (0 <= a <= b < n_cases):
            raise SystemExit(f"--cases: {tok!r} is out of range: the campaign has cases "
                             f"0-{n_cases - 1}")
        out.extend(range(a, b + 1))
    return list(dict.fromkeys(out))


def run_case(task) -> dict:
    """Fly one case; returns its row (note's units)."""
    camp_name, index, turnback, stop_time, settings = task
    spec = campaign_mod.load(camp_name).case(index)
    data = spec.scenario
    if turnback is not None:
        data.setdefault("guidance", {})["turnback"] = turnback
    for key, value in settings:
        campaign_mod.set_path(data, key, value)
    if stop_time is not None:
        data.setdefault("simulation", {})["stop_time_s"] = stop_time
    row = dict(spec.inputs)
    row["case"] = index
    wall0 = time.perf_counter()
    try:
        case = scenario.parse(data).case
        # mode at 1 Hz is enough to time the turn-back
        every = max(1, round(1.0 / case.step))
        result = reference.simulate(case, record_every=every)
    except Exception as exc:                      # a measurement: report and go on
        row.update(rendezvous=False, error=f"{type(exc).__name__}: {exc}",
                   wall_time_s=time.perf_counter() - wall0)
        return row
    s = report.result_summary(case.name, case.plant, result)
    modes = result.columns.get("guidance.mode", [])
    row.update({k: s[k] for k in RESULT_FIELDS if k in s})
    row["turnback_s"] = sum(1 for m in modes if m == MODE_TURN_BACK) * every * case.step
    row["wall_time_s"] = time.perf_counter() - wall0
    return row


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 1 else f"{v:.1f}"
    return str(v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--campaign", default="envelope", help="campaign file or shipped name")
    which = ap.add_mutually_exclusive_group(required=True)
    which.add_argument("--cases", nargs="+", help="case numbers or ranges a-b")
    which.add_argument("--all", action="store_true", help="every case of the campaign")
    which.add_argument("--from-csv", metavar="PATH", help="the cases of an earlier --csv")
    ap.add_argument("--slower-than", type=float, metavar="S",
                    help="with --from-csv: only cases slower than S seconds or not met")
    ap.add_argument("--turnback", choices=("on", "off", "scenario"), default="scenario")
    ap.add_argument("--stop-time", type=float, metavar="S", help="override the stop time")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="scenario keys to set in every case, e.g. "
                         "guidance.turnback_margin_s=120 (a TOML value)")
    ap.add_argument("--processes", type=int, default=1)
    ap.add_argument("--csv", metavar="PATH", help="write one row per case here")
    args = ap.parse_args(argv)

    camp = campaign_mod.load(args.campaign)
    if args.all:
        cases = list(range(camp.n_cases))
    elif args.cases:
        cases = parse_cases(args.cases, camp.n_cases)
    else:
        with open(args.from_csv, newline="") as fh:
            rows = list(csv.DictReader(fh))
        cases = [int(r["case"]) for r in rows
                 if args.slower_than is None or r["rendezvous"] != "True"
                 or float(r["time_s"]) > args.slower_than]
    turnback = {"on": True, "off": False, "scenario": None}[args.turnback]
    settings = []
    for item in args.set:
        key, eq, value = item.partition("=")
        try:
            settings.append((key.strip(), tomllib.loads(f"v = {value}")["v"]))
        except (tomllib.TOMLDecodeError, ValueError):
            raise SystemExit(f"--set: {item!r} is not KEY=VALUE with a TOML value") from None
        if not eq:
            raise SystemExit(f"--set: {item!r} is not KEY=VALUE")
    tasks = [(args.campaign, i, turnback, args.stop_time, settings) for i in cases]
    keys = camp.keys
    print(f"{camp.name}: {len(tasks)} cases, turnback {args.turnback}, "
          f"{' '.join(args.set) or 'no other settings'}, "
          f"{args.processes} process(es)", flush=True)
    print("  ".join(["case"] + [k.split(".")[-1] for k in keys]
                    + ["met", "time_s", "dist_ft", "turnback_s", "wall_s"]), flush=True)

    done = {}
    wall0 = time.perf_counter()
    writer = None
    fh = open(args.csv, "w", newline="") if args.csv else None
    try:
        if fh:
            writer = csv.DictWriter(fh, fieldnames=["case", *keys, *RESULT_FIELDS[1:]],
                                    extrasaction="ignore")
            writer.writeheader()
        ctx = multiprocessing.get_context("spawn")
        pool = ctx.Pool(args.processes) if args.processes > 1 else None
        it = (pool.imap_unordered(run_case, tasks) if pool else map(run_case, tasks))
        for n, row in enumerate(it, 1):
            done[row["case"]] = row
            print(f"[{n}/{len(tasks)}] " + "  ".join(
                [str(row["case"])] + [_fmt(row.get(k)) for k in keys]
                + [_fmt(row.get("rendezvous")), _fmt(row.get("time_s")),
                   _fmt(row.get("final_distance_ft")), _fmt(row.get("turnback_s")),
                   _fmt(row.get("wall_time_s"))]
                + ([row["error"]] if row.get("error") else [])), flush=True)
            if writer:
                writer.writerow(row)
                fh.flush()
        if pool:
            pool.close()
            pool.join()
    finally:
        if fh:
            fh.close()

    st = campaign_report.statistics(done)
    t = st["time_s"]
    pct = " / ".join(_fmt(t[k]) for k in ("p5", "p25", "p50", "p75", "p95", "p99", "max"))
    rows = [r for r in done.values() if r.get("rendezvous") is True]
    def worst(key):
        vals = [r[key] for r in rows if isinstance(r.get(key), float)]
        return max(vals) if vals else math.nan
    print(f"\n{st['rendezvous']}/{len(done)} met; time to rendezvous, s, "
          f"p5/p25/median/p75/p95/p99/max: {pct}")
    print(f"worst final distance {worst('final_distance_ft'):.3g} ft, heading error "
          f"{worst('final_heading_error_deg'):.3g} deg, airspeed error "
          f"{worst('final_airspeed_error_fps'):.3g} ft/s; "
          f"{sum(1 for r in rows if (r.get('turnback_s') or 0) > 0)} cases turned back; "
          f"{sum(1 for r in rows if r['time_s'] > 2000)} slower than 2,000 s; "
          f"wall {time.perf_counter() - wall0:.0f} s")
    return 0 if st["rendezvous"] == len(done) else 1


if __name__ == "__main__":
    sys.exit(main())
