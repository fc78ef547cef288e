"""How the guidance copes with the datalink: one link parameter at a time, on the
envelope campaign's starts, in-process (the reference engine, bit-identical to the
FMUs: tests/test_scenario_datalink.py).

Every setting is the realistic default link (10 Hz, 0.2 s latency, 2 %
loss; 3 ft, 0.1 ft/s, 0.05 deg of tanker state noise; 3 ft of receiver position
noise) with one thing changed: the latency, the message rate, the loss (independent,
or in outages), or every noise scaled.  Each is flown from the first N starts of
``cosim/campaigns/envelope.toml`` (its cases 0..N-1: right and left tanker turns
alternate).  The rendezvous rule and the end state are judged on the true states.

    python tools/datalink_study.py --starts 12 --workers 2 --out results/datalink_study
    python tools/datalink_study.py --plot-only --out results/datalink_study --docs docs

Rows go to OUT/runs.csv as they finish (a rerun skips the rows already there);
``--docs DIR`` writes the figures (datalink_*.png) there.  ``--acceptance M`` flies
cases 0..M-1 of ``envelope_datalink.toml`` (the default link) instead of the study.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import statistics
import sys
import time
from pathlib import Path

FT = 0.3048
EVERY = 8                         # record every 8th step (the hold time is counted on them)
END_STATE = (19.0, 0.01, 0.7)     # ft, deg, ft/s: the note's published end state

DEFAULT_LINK: dict = {}            # [datalink] with every key at its default
NOISE_KEYS = ("position_noise_ft", "velocity_noise_fps", "heading_noise_deg",
              "airspeed_noise_fps")
NOISE_DEFAULT = {"position_noise_ft": 3.0, "velocity_noise_fps": 0.1,
                 "heading_noise_deg": 0.05, "airspeed_noise_fps": 0.1}


def settings() -> list[tuple[str, float, dict, dict]]:
    """(axis, value, [datalink] table, [navigation] table) of every setting."""
    out = [("default", 0.0, {}, {})]
    out += [("latency_s", v, {"latency_s": v}, {}) for v in (0.0, 0.5, 1.0, 2.0, 3.0, 5.0)]
    out += [("rate_hz", v, {"rate_hz": v}, {}) for v in (1.0, 2.0, 5.0, 20.0, 80.0)]
    out += [("loss_nd", v, {"loss_nd": v}, {}) for v in (0.0, 0.1, 0.2, 0.3, 0.5)]
    out += [("loss_nd_outage_5s", v, {"loss_nd": v, "outage_mean_s": 5.0}, {})
            for v in (0.1, 0.3)]
    out += [("noise_x", v, {k: x * v for k, x in NOISE_DEFAULT.items()},
             {"position_noise_ft": 3.0 * v}) for v in (0.0, 3.0, 10.0, 30.0)]
    return out


FIELDS = ["axis", "value", "case", "rendezvous", "time_s", "final_distance_ft",
          "final_heading_error_deg", "final_airspeed_error_fps", "end_state_met",
          "holds_s", "error", "wall_s"]


def run_one(job):
    axis, value, link, nav, index, campaign_name = job
    from cosim import reference, scenario
    from cosim.campaigns import campaign

    spec = campaign.load(campaign_name).case(index)
    data = spec.scenario
    if campaign_name == "envelope":
        data["datalink"] = dict(link)
        data["navigation"] = dict(nav)
    w = time.perf_counter()
    result = reference.simulate_in_process(scenario.parse(data).case, record_every=EVERY)
    f = result.final
    e = (f["distance"] / FT, math.degrees(f["heading_error"]), f["airspeed_error"] / FT)
    met = bool(result.rendezvous and all(x < lim for x, lim in zip(e, END_STATE)))
    modes = result.columns["guidance.mode"]
    holds = sum(1 for m in modes if m == 3) * EVERY * data["simulation"].get("step_s", 0.0125)
    return {"axis": axis, "value": value, "case": index, "rendezvous": result.rendezvous,
            "time_s": result.time, "final_distance_ft": e[0],
            "final_heading_error_deg": e[1], "final_airspeed_error_fps": e[2],
            "end_state_met": met, "holds_s": holds, "error": result.error or "",
            "wall_s": time.perf_counter() - w}


def _done(path: Path) -> set:
    if not path.exists():
        return set()
    with path.open(newline="") as fh:
        return {(r["axis"], float(r["value"]), int(r["case"])) for r in csv.DictReader(fh)}


def run(args) -> None:
    from multiprocessing import Pool

    from tqdm import tqdm

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.acceptance:
        path = out / "acceptance.csv"
        jobs = [("default", 0.0, {}, {}, i, "envelope_datalink")
                for i in range(args.acceptance)]
    else:
        path = out / "runs.csv"
        # start-major: stopped early, every setting has the same starts
        jobs = [(a, v, link, nav, i, "envelope") for i in range(args.starts)
                for a, v, link, nav in settings()]
    done = _done(path)
    jobs = [j for j in jobs if (j[0], float(j[1]), j[4]) not in done]
    new = not path.exists()
    with path.open("a", newline="") as fh, Pool(args.workers) as pool:
        writer = csv.DictWriter(fh, FIELDS)
        if new:
            writer.writeheader()
        for row in tqdm(pool.imap_unordered(run_one, jobs), total=len(jobs), unit="run"):
            writer.writerow(row)
            fh.flush()
    print(f"{path}: {len(jobs)} runs added (load {os.getloadavg()[0]:.1f})")


def _read(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r["value"] = float(r["value"])
        for k in ("final_distance_ft", "final_heading_error_deg", "final_airspeed_error_fps",
                  "holds_s"):
            r[k] = float(r[k])
        r["rendezvous"] = r["rendezvous"] == "True"
        r["end_state_met"] = r["end_state_met"] == "True"
    return rows


DEFAULT_VALUE = {"latency_s": 0.2, "rate_hz": 10.0, "loss_nd": 0.02, "noise_x": 1.0}
LABEL = {"latency_s": "latency, s", "rate_hz": "message rate, Hz",
         "loss_nd": "messages lost, fraction", "noise_x": "noise, x the realistic link's"}


def table(rows: list[dict]) -> str:
    lines = ["| setting | starts | rendezvous | end state met | final distance, ft: median / max | heading error, deg: median / max | airspeed error, ft/s: median / max |",
             "|---|---|---|---|---|---|---|"]
    keys = []
    for r in rows:
        if (r["axis"], r["value"]) not in keys:
            keys.append((r["axis"], r["value"]))
    for axis, value in sorted(keys, key=lambda k: (k[0] != "default", k[0], k[1])):
        sel = [r for r in rows if (r["axis"], r["value"]) == (axis, value)]
        ok = [r for r in sel if r["rendezvous"]]

        def med_max(k):
            v = sorted(r[k] for r in ok)
            return f"{statistics.median(v):.3g} / {v[-1]:.3g}" if v else "-"
        name = "default link" if axis == "default" else f"{axis} = {value:g}"
        lines.append(f"| {name} | {len(sel)} | {len(ok)} | {sum(r['end_state_met'] for r in sel)} "
                     f"| {med_max('final_distance_ft')} | {med_max('final_heading_error_deg')} "
                     f"| {med_max('final_airspeed_error_fps')} |")
    return "\n".join(lines)


def plot(rows: list[dict], docs: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    base = [r for r in rows if r["axis"] == "default"]
    written = []
    metrics = (("final_distance_ft", "final distance, ft", END_STATE[0]),
               ("final_heading_error_deg", "final heading error, deg", END_STATE[1]),
               ("final_airspeed_error_fps", "final airspeed error, ft/s", END_STATE[2]))
    for axis in ("latency_s", "rate_hz", "loss_nd", "noise_x"):
        sel = [r for r in rows if r["axis"] == axis]
        sel += [dict(r, value=DEFAULT_VALUE[axis]) for r in base]
        if axis == "loss_nd":
            outage = [r for r in rows if r["axis"] == "loss_nd_outage_5s"]
        else:
            outage = []
        values = sorted({r["value"] for r in sel})
        fig, axes = plt.subplots(1, 4, figsize=(15, 3.6))
        for ax_rows, style, label in ((sel, "o-", "independent losses" if outage else None),
                                      (outage, "s--", "in 5 s outages")):
            if not ax_rows:
                continue
            vals = sorted({r["value"] for r in ax_rows})
            rate = [100.0 * sum(r["end_state_met"] for r in ax_rows if r["value"] == v)
                    / max(1, sum(1 for r in ax_rows if r["value"] == v)) for v in vals]
            rdv = [100.0 * sum(r["rendezvous"] for r in ax_rows if r["value"] == v)
                   / max(1, sum(1 for r in ax_rows if r["value"] == v)) for v in vals]
            axes[0].plot(vals, rate, style, color="tab:blue",
                         label=("end state met" + (f", {label}" if label else "")))
            axes[0].plot(vals, rdv, style, color="tab:gray", alpha=0.6,
                         label=("rendezvous declared" + (f", {label}" if label else "")))
            for ax, (key, title, limit) in zip(axes[1:], metrics):
                pts = [(r["value"], r[key]) for r in ax_rows if r["rendezvous"]]
                ax.plot([p[0] for p in pts], [max(p[1], 1e-6) for p in pts], "." if
                        style == "o-" else "x", color="tab:blue" if style == "o-" else
                        "tab:orange", alpha=0.6, label=label)
                med = []
                for v in vals:
                    s = sorted(r[key] for r in ax_rows if r["value"] == v and r["rendezvous"])
                    med.append(statistics.median(s) if s else math.nan)
                ax.plot(vals, med, style, color="black" if style == "o-" else "tab:orange",
                        lw=1, label="median" + (f", {label}" if label else ""))
        axes[0].set_ylim(-5, 105)
        axes[0].set_ylabel("% of starts")
        axes[0].legend(fontsize=7)
        for ax, (key, title, limit) in zip(axes[1:], metrics):
            ax.axhline(limit, color="tab:red", ls=":", label="note's end state")
            ax.set_yscale("log")
            ax.set_title(title, fontsize=9)
            ax.legend(fontsize=7)
        for ax in axes:
            ax.set_xlabel(LABEL[axis])
            ax.axvline(DEFAULT_VALUE[axis], color="tab:green", lw=0.8, alpha=0.5)
            if axis in ("rate_hz", "noise_x"):
                ax.set_xscale("symlog", linthresh=1.0)
                ax.set_xlim(*((0.0, 40.0) if axis == "noise_x" else (0.8, 100.0)))
        n = len({r["case"] for r in sel})
        fig.suptitle(f"{LABEL[axis]}: {n} envelope starts, the realistic link otherwise "
                     f"(green line: its value)", fontsize=10)
        fig.tight_layout()
        path = docs / f"datalink_{axis.removesuffix('_s').removesuffix('_hz').removesuffix('_nd')}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        written.append(path)
    return written


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=12, help="envelope starts per setting")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="results/datalink_study")
    p.add_argument("--docs", default=None, help="write the figures into this folder")
    p.add_argument("--plot-only", action="store_true")
    p.add_argument("--acceptance", type=int, default=0,
                   help="fly cases 0..M-1 of envelope_datalink.toml instead")
    args = p.parse_args(argv)
    if not args.plot_only:
        run(args)
    out = Path(args.out)
    for name in ("runs.csv", "acceptance.csv"):
        if (out / name).exists():
            rows = _read(out / name)
            print(f"\n{name}:\n{table(rows)}")
            if name == "runs.csv" and args.docs:
                for path in plot(rows, Path(args.docs)):
                    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
