"""Speedup of the local sweep pool: the same campaign on 1 and on 2 (or more) workers.

    python tools/bench_sweep.py [--cases 12] [--stop-time 300] [--workers 1,2] [--repeat 3]

Every case flies the Fig. 2 start with another receiver heading for exactly
``--stop-time`` simulated seconds (the rendezvous rule is switched off), so each case is
the same amount of work.  Each worker count runs ``--repeat`` times, interleaved; the
speedup uses the best wall time of each.  The times include starting the worker
processes and extracting the FMUs, as a user of ``rendezvous sweep`` sees them.

The machine may be shared: the script prints the load average and how much CPU time
other processes took during each run (from /proc/stat), and the share of a core each
worker got, so that a disturbed measurement shows as one.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from cosim import system
from cosim.campaigns import campaign as campaign_mod, sweep as sweep_mod


def _cpu_counters() -> tuple[float, float] | None:
    """(busy, steal) CPU seconds of this machine so far, from /proc/stat: busy is what
    all processes used, steal what the hypervisor gave to other machines while this
    one wanted to run."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except OSError:
        return None
    v = [int(x) for x in fields]
    tick = os.sysconf("SC_CLK_TCK")
    busy = v[0] + v[1] + v[2] + v[5] + v[6]   # user nice system irq softirq
    return busy / tick, (v[7] if len(v) > 7 else 0) / tick


def _spin(n: int) -> float:
    t = time.perf_counter()
    s = 0
    for i in range(n):
        s += i * i % 7
    return time.perf_counter() - t


def machine_scaling(processes: int, seconds: float = 2.0, repeat: int = 5) -> float:
    """Throughput of ``processes`` copies of a pure-Python loop over one copy alone
    (median of ``repeat`` alternating trials): what this machine allows, whatever the
    sweep does."""
    import multiprocessing
    import statistics
    n = int(2_000_000 * seconds / max(_spin(2_000_000), 1e-3))
    ratios = []
    with multiprocessing.get_context("spawn").Pool(processes) as pool:
        pool.map(_spin, [1000] * processes)   # started
        for _ in range(repeat):
            alone = pool.apply(_spin, (n,))
            t0 = time.perf_counter()
            pool.map(_spin, [n] * processes, chunksize=1)
            ratios.append(processes * alone / (time.perf_counter() - t0))
    return statistics.median(ratios)


def bench_campaign(cases: int, stop_time_s: float) -> campaign_mod.Campaign:
    return campaign_mod.parse({
        "name": "sweep benchmark", "base": "fig2", "seed": 1, "samples": cases,
        "set": {"simulation.stop_time_s": stop_time_s, "rendezvous.hold_s": 1e5},
        "vary": {"receiver.heading_deg": {"uniform": [0.0, 360.0]}},
    })


def run_once(camp, workers: int, fmu_dir: Path) -> dict:
    out = Path(tempfile.mkdtemp(prefix="rendezvous-bench-"))
    try:
        load0 = os.getloadavg()[0]
        c0, cpu_self0 = _cpu_counters(), time.process_time()
        t0 = time.perf_counter()
        res = sweep_mod.sweep(camp, out, workers=workers, fmu_dir=fmu_dir, progress=False)
        wall = time.perf_counter() - t0
        c1, cpu_self1 = _cpu_counters(), time.process_time()
    finally:
        shutil.rmtree(out, ignore_errors=True)
    rows = res.rows
    cpu_cases = sum(r["cpu_time_s"] or 0.0 for r in rows.values())
    case_wall = sum(r["wall_time_s"] or 0.0 for r in rows.values())
    others = steal = None
    if c0 is not None and c1 is not None:
        # ours: the cases' CPU and this process; the workers' start-up is not measured
        # and counts as others'
        others = max(0.0, (c1[0] - c0[0]) - cpu_cases - (cpu_self1 - cpu_self0))
        steal = c1[1] - c0[1]
    per_worker: dict = {}
    for r in rows.values():
        per_worker[r["worker"]] = per_worker.get(r["worker"], 0.0) + (r["wall_time_s"] or 0.0)
    return {"workers": workers, "wall": wall, "load": load0,
            "cases_span": max(per_worker.values(), default=0.0),
            "cases_total": case_wall,
            "steal_cores": None if steal is None else steal / wall,
            "sim": sum(r["sim_time_s"] or 0.0 for r in rows.values()),
            "cpu_share": cpu_cases / case_wall if case_wall > 0 else None,
            "others_cores": None if others is None else others / wall,
            "results": {i: (r["final_distance_ft"], r["steps"]) for i, r in rows.items()},
            "errors": sum(1 for r in rows.values() if r.get("error"))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=12)
    ap.add_argument("--stop-time", type=float, default=300.0, help="simulated s per case")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fmus", type=Path, default=system.DEFAULT_FMU_DIR)
    args = ap.parse_args(argv)
    counts = [int(x) for x in args.workers.split(",")]
    camp = bench_campaign(args.cases, args.stop_time)
    system.ensure_fmus(args.fmus)
    cores = sweep_mod.default_workers()
    print(f"sweep benchmark: {args.cases} cases x {args.stop_time:g} s simulated each "
          f"(Fig. 2 start, headings varied), {cores} cores, load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())} before")
    print(f"  {'workers':>7}  {'wall, s':>8}  {'sim-s per wall-s':>16}  "
          f"{'core share per case':>19}  {'other processes, cores':>22}  "
          f"{'stolen by the host, cores':>25}")
    runs = []
    for _ in range(max(1, args.repeat)):
        for n in counts:
            r = run_once(camp, n, args.fmus)
            runs.append(r)
            fmt = lambda v: "-" if v is None else f"{v:.2f}"   # noqa: E731
            print(f"  {n:>7}  {r['wall']:>8.2f}  {r['sim'] / r['wall']:>16.0f}  "
                  f"{fmt(r['cpu_share']):>19}  {fmt(r['others_cores']):>22}  "
                  f"{fmt(r['steal_cores']):>25}", flush=True)
    walls = {n: sorted(r["wall"] for r in runs if r["workers"] == n) for n in counts}
    spans = {n: sorted(r["cases_span"] for r in runs if r["workers"] == n) for n in counts}
    same = len({tuple(sorted(r["results"].items())) for r in runs}) == 1
    errors = sum(r["errors"] for r in runs)
    base = counts[0]
    med = lambda xs: xs[len(xs) // 2]   # noqa: E731
    for n in counts[1:]:
        print(f"  speedup of {n} workers over {base}, end to end: best "
              f"{walls[base][0] / walls[n][0]:.2f}, median {med(walls[base]) / med(walls[n]):.2f}"
              f" (of {args.repeat}); cases alone (without starting the workers): best "
              f"{spans[base][0] / spans[n][0]:.2f}")
        print(f"  the machine itself: {n} copies of a pure-Python loop run "
              f"{machine_scaling(n):.2f}x the throughput of one")
    print(f"  every run gave the same results: {'yes' if same else 'NO'}; "
          f"case errors: {errors}")
    disturbed = [r for r in runs if (r["others_cores"] or 0.0) > 0.2]
    if disturbed:
        print(f"  note: other processes used up to "
              f"{max(r['others_cores'] for r in disturbed):.2f} cores during "
              f"{len(disturbed)} of {len(runs)} runs; the figures are disturbed by them")
    return 0 if same and not errors else 1


if __name__ == "__main__":
    raise SystemExit(main())
