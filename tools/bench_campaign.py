"""Campaign speed: the first cases of a campaign (default the shipped envelope) through
the FMUs on the local pool, and what the whole campaign would take at that rate.

    python tools/bench_campaign.py [--campaign envelope] [--cases 8] [--workers 2]
                                   [--fmus DIR]

Runs the first ``--cases`` cases with ``rendezvous sweep``'s machinery (local pool,
one master per worker reused across its cases) into a temporary folder, and prints
the wall time, the simulated seconds per wall second, the cases' own CPU time per
simulated second, and the load average.  The projection for all cases divides the
simulated time of the whole envelope, 483,510 s (measured when all 500 cases were run
with the turn-back addition on, its default: docs/results.md, "The envelope with the
turn-back addition"; the results, hence the simulated time, are the same at any speed),
by the measured rate: a projection, not a measurement of the 500 cases.  Cases differ
in length (183 s to 2,250 s simulated), so a few cases give a rough rate only; the
start of the workers and the extraction of the FMUs are in the wall time, as a user
of ``rendezvous sweep`` sees them.  A measurement script, not a test.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from cosim import system
from cosim.campaigns import campaign as campaign_mod, sweep as sweep_mod

#: Simulated seconds of all 500 envelope cases with the turn-back addition on (its
#: default; docs/results.md, "The envelope with the turn-back addition"; 562,609 s
#: with the note's law alone).
ENVELOPE_SIMULATED_S = 483_510.0


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f} ({os.cpu_count()} cores)"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--campaign", default="envelope")
    parser.add_argument("--cases", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--fmus", type=Path, default=system.DEFAULT_FMU_DIR)
    args = parser.parse_args(argv)
    camp = campaign_mod.load(args.campaign)
    system.ensure_fmus(args.fmus)
    out = Path(tempfile.mkdtemp(prefix="rendezvous-bench-campaign-"))
    try:
        print(f"campaign {camp.name}: first {args.cases} of {camp.n_cases} cases on "
              f"{args.workers} worker(s); {_load()} (before)")
        t0 = time.perf_counter()
        res = sweep_mod.sweep(camp, out, workers=args.workers, fmu_dir=args.fmus,
                              progress=False, max_cases=args.cases)
        wall = time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)
    rows = list(res.rows.values())
    sim = sum(r["sim_time_s"] or 0.0 for r in rows)
    cpu = sum(r["cpu_time_s"] or 0.0 for r in rows)
    errors = sum(1 for r in rows if r.get("error"))
    rate = sim / wall
    print(f"  {len(rows)} cases, {sim:,.0f} s simulated in {wall:.1f} s wall: {rate:.0f} "
          f"simulated s per wall s on {args.workers} worker(s); the cases' CPU "
          f"{1e3 * cpu / sim:.2f} ms per simulated s ({sim / cpu:.0f}x real time per core)"
          f"; {errors} case error(s)")
    if camp.name == "envelope":
        print(f"  projection for all {camp.n_cases} cases ({ENVELOPE_SIMULATED_S:,.0f} s "
              f"simulated): {ENVELOPE_SIMULATED_S / rate / 60:.1f} min wall on "
              f"{args.workers} worker(s) at this rate; "
              f"{ENVELOPE_SIMULATED_S * cpu / sim / args.workers / 60:.1f} min at the cases' "
              f"CPU rate with {args.workers} whole cores")
    print(f"  {_load()} (after)")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
