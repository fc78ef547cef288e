"""Run chosen cases of a campaign (default: the shipped envelope) in-process.

The cases are expanded by the project's own campaign code
(:meth:`cosim.campaigns.campaign.Campaign.case`: the same scenario dicts
``rendezvous sweep`` runs) and flown with the in-process reference engine
(:func:`cosim.reference.simulate_in_process`, bit-identical to the FMU path and about 4x
cheaper), on 1 or more processes.  Prints one line per case as it finishes, then the
campaign statistics of the cases run.  A measurement script: it asserts nothing.

    python tools/envelope_cases.py --cases 55 107                # two cases
    python tools/envelope_cases.py --cases 0-99 --turnback off   # the law alone
    python tools/envelope_cases.py --all --processes 2 --csv /tmp/envelope_on.csv
    python tools/envelope_cases.py --from-csv /tmp/envelope_off.csv --slower-than 2000
    python tools/envelope_cases.py --cases 324 148 --tracks /tmp/tracks   # plots

``--turnback on|off`` sets ``guidance.turnback`` in every case (the turn-back
addition, guidance_fmu/turnback.py); ``scenario`` (the default) leaves the campaign's
own setting, i.e. the guidance default.  ``--from-csv`` takes the cases from an
earlier ``--csv`` (with ``--slower-than``: those slower than that, or not met).
``--tracks DIR`` draws each case's tracks (coloured by guidance mode) and its range and
headings over time into DIR/case_<n>.png.
"""

from __future__ import annotations

import argparse
import csv
import math
import multiprocessing
import pathlib
import sys
import time
import tomllib

from cosim import reference, report, scenario
from cosim.campaigns import campaign as campaign_mod
from cosim.campaigns import report as campaign_report
from cosim.units import FT
from guidance_fmu import MODE_PN, MODE_PN_LOOKAHEAD, MODE_REORIENT, MODE_TURN_BACK
from guidance_fmu.link import MODE_HOLD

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


#: Recorded columns a --tracks plot needs.
TRACK_COLUMNS = ("time", "receiver.north", "receiver.east", "receiver.heading",
                 "tanker.north", "tanker.east", "tanker.heading", "guidance.mode")
MODE_NAMES = {MODE_REORIENT: "reorientation (Eq. 6)", MODE_PN: "PN",
              MODE_PN_LOOKAHEAD: "PN, look-ahead", MODE_TURN_BACK: "turn-back addition",
              MODE_HOLD: "course held"}


def run_case(task) -> dict:
    """Fly one case; returns its row (note's units), with its 1 Hz track under
    ``"track"`` if asked for."""
    camp_name, index, turnback, stop_time, settings, tracks = task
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
        result = reference.simulate_in_process(case, record_every=every)
    except Exception as exc:                      # a measurement: report and go on
        row.update(rendezvous=False, error=f"{type(exc).__name__}: {exc}",
                   wall_time_s=time.perf_counter() - wall0)
        return row
    s = report.result_summary(case.name, case.plant, result)
    modes = result.columns.get("guidance.mode", [])
    row.update({k: s[k] for k in RESULT_FIELDS if k in s})
    row["turnback_s"] = sum(1 for m in modes if m == MODE_TURN_BACK) * every * case.step
    row["wall_time_s"] = time.perf_counter() - wall0
    if tracks:
        row["track"] = {k: list(result.columns[k]) for k in TRACK_COLUMNS}
    return row


def plot_track(row: dict, path) -> None:
    """The case's tracks in nmi, coloured by guidance mode, and range and headings over
    time, into ``path`` (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = row["track"]
    t, modes = tr["time"], tr["guidance.mode"]
    nmi = campaign_mod.NMI_FT * FT
    fig, (ax, ax_r) = plt.subplots(1, 2, figsize=(13, 5.5))
    ax.plot([e / nmi for e in tr["tanker.east"]], [n / nmi for n in tr["tanker.north"]],
            "k-", lw=1, label="tanker")
    for mode, name in MODE_NAMES.items():
        pts = [(e / nmi, n / nmi) for e, n, m in zip(tr["receiver.east"],
                                                     tr["receiver.north"], modes) if m == mode]
        if pts:
            ax.plot(*zip(*pts), ".", ms=2, label=f"receiver: {name}")
    for k in range(0, len(t), max(1, len(t) // 12)):     # who is where, every ~1/12
        ax.plot([tr["receiver.east"][k] / nmi, tr["tanker.east"][k] / nmi],
                [tr["receiver.north"][k] / nmi, tr["tanker.north"][k] / nmi],
                ":", color="grey", lw=0.6)
        ax.annotate(f"{t[k]:.0f} s", (tr["receiver.east"][k] / nmi,
                                      tr["receiver.north"][k] / nmi), fontsize=7)
    ax.set(xlabel="east, nmi", ylabel="north, nmi", aspect="equal")
    ax.legend(fontsize=7)
    met = f"met at {row['time_s']:.0f} s" if row.get("rendezvous") else "not met"
    ax.set_title(f"envelope case {row['case']}: {met}")
    rng = [math.hypot(rn - tn, re - te) / nmi for rn, re, tn, te in
           zip(tr["receiver.north"], tr["receiver.east"], tr["tanker.north"],
               tr["tanker.east"])]
    ax_r.plot(t, rng, "C0", label="range, nmi")
    ax_r.set(xlabel="time, s", ylabel="range, nmi")
    ax_h = ax_r.twinx()
    for key, style in (("receiver.heading", "C3"), ("tanker.heading", "k")):
        ax_h.plot(t, [math.degrees(h) % 360.0 for h in tr[key]], style, lw=0.8,
                  label=key.replace(".", " "))
    ax_h.set(ylabel="heading, deg", ylim=(0, 360))
    ax_r.legend(loc="upper left", fontsize=7)
    ax_h.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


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
    ap.add_argument("--tracks", metavar="DIR", type=pathlib.Path,
                    help="draw each case's tracks, range and headings into DIR/case_<n>.png")
    args = ap.parse_args(argv)
    if args.tracks:
        args.tracks.mkdir(parents=True, exist_ok=True)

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
    tasks = [(args.campaign, i, turnback, args.stop_time, settings, bool(args.tracks))
             for i in cases]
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
            if args.tracks and "track" in row:
                plot_track(row, args.tracks / f"case_{row['case']}.png")
                del row["track"]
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
