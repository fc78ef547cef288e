"""A campaign's report from its ``cases.csv``: the map, the histograms, the printed
summary and the worst cases written out as runnable scenario files."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ..report import atomic_file
from .campaign import NMI_FT, Campaign

PERCENTILES = (5, 25, 50, 75, 95, 99)


# --- writing scenario files -------------------------------------------------------------
def _toml_key(k: str) -> str:
    if k and all(c.isalnum() or c in "_-" for c in k):
        return k
    return json.dumps(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as a TOML value")


def dump_toml(data: dict, header: str = "") -> str:
    """TOML text of a scenario-like dict: scalars and lists, tables, arrays of tables.
    Floats are written with ``repr``, so reading the text back gives the same values."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]

    def table(node: dict, prefix: str) -> None:
        subs, arrays = [], []
        for k, v in node.items():
            if isinstance(v, dict):
                subs.append((k, v))
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                arrays.append((k, v))
            else:
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs:
            name = f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k)
            lines.extend(["", f"[{name}]"])
            table(v, name)
        for k, items in arrays:
            name = f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k)
            for item in items:
                lines.extend(["", f"[[{name}]]"])
                table(item, name)
    table(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"


# --- statistics ------------------------------------------------------------------------
def status(row: dict) -> str:
    """'rendezvous', 'no rendezvous' (stop time reached) or 'error'."""
    if row.get("error"):
        return "error"
    return "rendezvous" if row.get("rendezvous") is True else "no rendezvous"


def percentile(values: list[float], p: float) -> float | None:
    """Linear-interpolation percentile (numpy's default method)."""
    xs = sorted(values)
    if not xs:
        return None
    pos = (len(xs) - 1) * p / 100.0
    lo = math.floor(pos)
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)


def statistics(rows: dict[int, dict], n_cases: int | None = None) -> dict:
    done = len(rows)
    by = {"rendezvous": 0, "no rendezvous": 0, "error": 0}
    for r in rows.values():
        by[status(r)] += 1
    times = [r["time_s"] for r in rows.values()
             if status(r) == "rendezvous" and isinstance(r.get("time_s"), float)]
    dists = [r["final_distance_ft"] for r in rows.values()
             if status(r) == "rendezvous" and isinstance(r.get("final_distance_ft"), float)]
    return {
        "cases": n_cases if n_cases is not None else done,
        "done": done,
        "rendezvous": by["rendezvous"],
        "no_rendezvous": by["no rendezvous"],
        "errors": by["error"],
        "success_rate": by["rendezvous"] / done if done else None,
        "time_s": {f"p{p}": percentile(times, p) for p in PERCENTILES}
                  | {"min": min(times, default=None), "max": max(times, default=None),
                     "mean": sum(times) / len(times) if times else None},
        "final_distance_ft": {f"p{p}": percentile(dists, p) for p in (50, 95)}
                             | {"max": max(dists, default=None)},
        "simulated_s": sum(r["sim_time_s"] for r in rows.values()
                           if isinstance(r.get("sim_time_s"), float)),
    }


def worst(rows: dict[int, dict], n: int) -> list[dict]:
    """Errors first, then the cases without rendezvous (farthest final distance
    first), then the slowest rendezvous."""
    def key(r):
        s = status(r)
        if s == "error":
            return (0, r["case"])
        if s == "no rendezvous":
            return (1, -(r.get("final_distance_ft") or 0.0), r["case"])
        return (2, -(r.get("time_s") or 0.0), r["case"])
    return sorted(rows.values(), key=key)[:max(0, n)]


def write_worst(campaign: Campaign, rows: list[dict], folder: Path) -> list[Path]:
    """Each row's scenario as a runnable file ``folder/case_NNNN.toml``."""
    folder.mkdir(parents=True, exist_ok=True)
    width = max(4, len(str(campaign.n_cases - 1)))
    paths = []
    for r in rows:
        spec = campaign.case(r["case"])
        inputs = "\n".join(f"  {k} = {v!r}" for k, v in spec.inputs.items())
        header = (f"{campaign.name}, case {spec.index}: {status(r)}"
                  + (f" at {r['time_s']:.1f} s" if status(r) == "rendezvous" else "")
                  + f"\nfrom campaign {campaign.source or campaign.name} (seed {campaign.seed}); "
                  f"rerun with: rendezvous run THIS_FILE\nvaried inputs:\n{inputs}")
        if r.get("error"):
            header += f"\nerror: {r['error'][:300]}"
        p = folder / f"case_{spec.index:0{width}d}.toml"
        with atomic_file(p, encoding="utf-8") as fh:
            fh.write(dump_toml(spec.scenario, header))
        paths.append(p)
    return paths


# --- figures -----------------------------------------------------------------------------
def _save(fig, path: Path) -> None:
    """``fig`` as a PNG, under a temporary name renamed into place (never half-written)."""
    import matplotlib.pyplot as plt
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        fig.savefig(tmp, dpi=110, format="png")
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)


#: at most this many range rings on the map (plus the one around the farthest start)
MAX_RINGS = 6
#: a start farther than this many times the next closer one (and farther than
#: OUTLIER_FLOOR_NMI times it) is beyond the map: drawn at its edge and labelled
OUTLIER_GAP = 100.0
OUTLIER_FLOOR_NMI = 10.0


def start_ranges(rows: dict[int, dict]) -> dict[int, tuple[float, float]]:
    """Each case's receiver start relative to the tanker: (east, north) in nmi
    (nan where cases.csv has none)."""
    def nmi(v):
        return v / NMI_FT if isinstance(v, (int, float)) and not isinstance(v, bool) \
            else math.nan
    return {i: (nmi(r.get("start_east_of_tanker_ft")), nmi(r.get("start_north_of_tanker_ft")))
            for i, r in rows.items()}


def map_extent(ranges: list[float]) -> float:
    """The map's radius, nmi: the farthest start but those far beyond all the others
    (a gap of more than OUTLIER_GAP times the next closer start, and at least
    OUTLIER_GAP * OUTLIER_FLOOR_NMI from the tanker)."""
    rs = sorted(r for r in ranges if math.isfinite(r))
    if not rs:
        return OUTLIER_FLOOR_NMI
    extent = rs[0]
    for r in rs[1:]:
        if r > OUTLIER_GAP * max(extent, OUTLIER_FLOOR_NMI):
            break
        extent = r
    return extent if extent > 0 else OUTLIER_FLOOR_NMI


def ring_radii(extent: float) -> list[float]:
    """Range rings at a round step, nmi: at most MAX_RINGS + 1, the last one at or
    beyond ``extent``."""
    from matplotlib.ticker import MaxNLocator
    ticks = MaxNLocator(nbins=MAX_RINGS, steps=[1, 2, 2.5, 5, 10]).tick_values(0.0, extent)
    rings = []
    for t in ticks:
        if t > 0:
            rings.append(float(t))
            if t >= extent:
                break
    return rings


def plot_map(path: Path, rows: dict[int, dict], title: str, tanker_heading_deg: float = 0.0,
             stop_time_s: float | None = None) -> None:
    """Receiver starts relative to the tanker's start (north up), coloured by time to
    rendezvous; cases without rendezvous or with an error marked.  The map spans the
    starts (:func:`map_extent`); a start far beyond all the others is drawn at the
    map's edge in its direction and labelled with its range; one that is not finite
    is counted in the title."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 8))
    ok = [r for r in rows.values() if status(r) == "rendezvous"]
    bad = [r for r in rows.values() if status(r) != "rendezvous"]
    starts = start_ranges(rows)
    extent = map_extent([math.hypot(e, n) for e, n in starts.values()])
    edge = 1.08 * extent
    beyond, lost = {}, []      # case -> range, nmi; cases with no start to draw
    where = {}
    for i, (e, n) in starts.items():
        rng = math.hypot(e, n)
        if rng <= extent:
            where[i] = (e, n)
            continue
        b = math.atan2(e, n)   # also defined for one infinite coordinate
        if not math.isfinite(b):
            lost.append(i)
            where[i] = (math.nan, math.nan)
            continue
        beyond[i] = rng
        where[i] = (edge * math.sin(b), edge * math.cos(b))

    def xy(rs):
        return [where[r["case"]][0] for r in rs], [where[r["case"]][1] for r in rs]
    rings = ring_radii(extent)
    for ring in rings:
        ax.add_patch(plt.Circle((0, 0), ring, fill=False, ls=":", lw=0.7, color="0.6"))
        ax.annotate(f"{ring:g} nmi", (0, ring), fontsize=7, color="0.5", ha="center",
                    va="bottom")
    if ok:
        x, y = xy(ok)
        sc = ax.scatter(x, y, c=[r["time_s"] for r in ok], cmap="viridis", s=18,
                        edgecolors="none")
        fig.colorbar(sc, ax=ax, shrink=0.8, label="time to rendezvous, s")
    for kind, marker, colour in (("no rendezvous", "x", "tab:red"), ("error", "s", "black")):
        rs = [r for r in bad if status(r) == kind]
        if rs:
            x, y = xy(rs)
            label = kind if kind == "error" or stop_time_s is None else \
                f"no rendezvous by {stop_time_s:g} s"
            ax.scatter(x, y, marker=marker, s=60, color=colour, lw=2, label=f"{label} ({len(rs)})")
            for r, xi, yi in zip(rs, x, y):
                if r["case"] not in beyond and math.isfinite(xi + yi):
                    ax.annotate(str(r["case"]), (xi, yi), textcoords="offset points",
                                xytext=(5, 4), fontsize=8, color=colour)
    if beyond:
        far = sorted(beyond, key=beyond.get, reverse=True)
        x, y = zip(*(where[i] for i in far))
        ax.scatter(x, y, marker="o", s=140, facecolors="none", edgecolors="tab:purple",
                   lw=1.5, label=f"start beyond the map, drawn at its edge ({len(far)})")
        for i in far[:20]:     # the farthest; the rest are in cases.csv
            e, n = where[i]    # the label outside the edge, away from the tanker
            ax.annotate(f"case {i}: {beyond[i]:.3g} nmi", (e, n), textcoords="offset points",
                        xytext=(12 * e / edge, 12 * n / edge), fontsize=7,
                        color="tab:purple", ha="left" if e >= 0 else "right",
                        va="bottom" if n >= 0 else "top")
    ax.plot(0, 0, marker=(3, 0, -tanker_heading_deg), ms=14, color="tab:red", ls="none",
            label="tanker start and heading")
    ax.set_xlabel("receiver start east of the tanker, nmi")
    ax.set_ylabel("receiver start north of the tanker, nmi")
    n_ok = len(ok)
    ax.set_title(f"{title}: {n_ok} of {len(rows)} starts reach rendezvous"
                 + (f"\n({len(lost)} start(s) not finite, not drawn: case "
                    f"{', '.join(map(str, sorted(lost)[:5]))}{', ...' if len(lost) > 5 else ''})"
                    if lost else ""))
    lim = (1.35 if beyond else 1.1) * max(rings[-1], edge if beyond else 0.0)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.2)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def plot_histograms(path: Path, rows: dict[int, dict], title: str) -> None:
    """Time to rendezvous and final distance, over the cases that reached it."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    ok = [r for r in rows.values() if status(r) == "rendezvous"]
    times = [r["time_s"] for r in ok]
    dists = [r["final_distance_ft"] for r in ok if isinstance(r.get("final_distance_ft"), float)]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    if times:
        a1.hist(times, bins=min(40, max(5, len(times) // 5)), color="tab:blue", alpha=0.8)
        for p, ls in ((50, "-"), (95, "--")):
            v = percentile(times, p)
            a1.axvline(v, color="k", ls=ls, lw=1, label=f"p{p} = {v:.0f} s")
        a1.legend(fontsize=8)
    a1.set_xlabel("time to rendezvous, s")
    a1.set_ylabel("cases")
    positive = [d for d in dists if d > 0]
    if positive:
        lo, hi = min(positive), max(positive)
        if hi > lo * 1.01:
            bins = [lo * (hi / lo) ** (i / 30) for i in range(31)]
            a2.set_xscale("log")
        else:
            bins = 10
        a2.hist(positive, bins=bins, color="tab:green", alpha=0.8)
    a2.set_xlabel("final distance to the aim point, ft")
    a2.set_ylabel("cases")
    fig.suptitle(f"{title}: {len(ok)} of {len(rows)} cases reach rendezvous")
    for ax in (a1, a2):
        ax.grid(True, alpha=0.3)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))    # counts of cases
    fig.tight_layout()
    _save(fig, path)


# --- the whole report -----------------------------------------------------------------
def _fmt(v, spec=".1f") -> str:
    return "-" if v is None else format(v, spec)


def summary_text(campaign: Campaign, stats: dict, worst_rows: list[dict],
                 worst_paths: list[Path]) -> str:
    done, n = stats["done"], stats["cases"]
    rate = stats["success_rate"]
    t = stats["time_s"]
    lines = [f"campaign {campaign.name}: {done} of {n} cases done",
             f"  rendezvous: {stats['rendezvous']} of {done} "
             f"({_fmt(None if rate is None else 100 * rate, '.1f')}%)",
             f"  failed: {stats['no_rendezvous']} without rendezvous by the stop time, "
             f"{stats['errors']} with an error",
             "  time to rendezvous, s: " + ", ".join(
                 f"p{p} {_fmt(t[f'p{p}'], '.1f')}" for p in PERCENTILES)
             + f", max {_fmt(t['max'], '.1f')}",
             f"  final distance, ft: median {_fmt(stats['final_distance_ft']['p50'], '.3g')}, "
             f"p95 {_fmt(stats['final_distance_ft']['p95'], '.3g')}, "
             f"max {_fmt(stats['final_distance_ft']['max'], '.3g')}"]
    if worst_rows:
        lines.append("  worst cases (rerun one with: rendezvous run FILE):")
        lines.append(f"    {'case':>5}  {'result':<13}  {'time, s':>8}  {'final dist, ft':>14}  file")
        for r, p in zip(worst_rows, worst_paths):
            lines.append(f"    {r['case']:>5}  {status(r):<13}  {_fmt(r.get('time_s'), '.1f'):>8}  "
                         f"{_fmt(r.get('final_distance_ft'), '.4g'):>14}  {p}")
            if r.get("error"):
                lines.append(f"           error: {r['error'][:200]}")
    return "\n".join(lines)


def write_report(campaign: Campaign, rows: dict[int, dict], out_dir: Path,
                 n_worst: int = 10) -> str:
    """map.png, histograms.png, summary.json and worst/*.toml in ``out_dir``;
    returns the summary text."""
    out_dir = Path(out_dir)
    stats = statistics(rows, campaign.n_cases)
    w = worst(rows, n_worst)
    folder = out_dir / "worst"
    if folder.is_dir():
        for old in folder.glob("case_*.toml"):
            old.unlink()
    paths = write_worst(campaign, w, folder) if w else []
    heading = float(campaign.base.get("tanker", {}).get("heading_deg", 0.0))
    stop = campaign.fixed.get("simulation.stop_time_s",
                              campaign.base.get("simulation", {}).get("stop_time_s"))
    if rows:
        plot_map(out_dir / "map.png", rows, campaign.name, heading,
                 stop if "simulation.stop_time_s" not in campaign.keys else None)
        plot_histograms(out_dir / "histograms.png", rows, campaign.name)
    with atomic_file(out_dir / "summary.json", encoding="utf-8") as fh:
        fh.write(json.dumps(stats | {"campaign": campaign.name,
                                     "worst": [{"case": r["case"], "result": status(r),
                                                "file": str(p)} for r, p in zip(w, paths)]},
                            indent=2) + "\n")
    return summary_text(campaign, stats, w, paths)
