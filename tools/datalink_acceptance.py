"""The datalink's acceptance on both plants: the Fig. 2 and Table 2 starts over the
realistic default link ([datalink] and [navigation] with every key at its default:
10 Hz, 0.2 s latency, 2 % loss; 3 ft, 0.1 ft/s, 0.05 deg of tanker state noise; 3 ft of
receiver position noise), on the point mass and the 6-DOF plant, judged on the true
states against the note's end state (19 ft, 0.01 deg, 0.7 ft/s).

    python tools/datalink_acceptance.py                    # both plants, in-process
    python tools/datalink_acceptance.py --engine fmi --plants point-mass

Prints a Markdown table (the one in docs/datalink.md) and exits 1 if a start misses.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

STARTS = ("fig2", "table2_square", "table2_diamond", "table2_circle")
FT = 0.3048
END_STATE = (19.0, 0.01, 0.7)


def main(argv=None) -> int:
    from cosim import engines, scenario

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plants", default="point-mass,jsbsim")
    p.add_argument("--engine", default="reference", choices=engines.ENGINES)
    p.add_argument("--fmus", default="fmus")
    args = p.parse_args(argv)
    print("| start | plant | rendezvous at, s | final distance, ft (< 19) | heading error, "
          "deg (< 0.01) | airspeed error, ft/s (< 0.7) | held course, s | met |")
    print("|---|---|---|---|---|---|---|---|")
    missed = 0
    for plant in args.plants.split(","):
        for name in STARTS:
            data = scenario.read_toml(scenario.resolve(name), "scenario")
            data["simulation"]["plant"] = plant
            data.update(datalink={}, navigation={})
            case = scenario.parse(data).case
            wall = time.perf_counter()
            r = engines.simulate_with(case, args.engine, fmu_dir=args.fmus, record_every=8)
            f = r.final
            e = (f["distance"] / FT, math.degrees(f["heading_error"]),
                 f["airspeed_error"] / FT)
            met = r.rendezvous and all(x < lim for x, lim in zip(e, END_STATE))
            missed += not met
            held = sum(1 for m in r.columns["guidance.mode"] if m == 3) * 8 * case.step
            print(f"| {case.name} | {plant} | {f'{r.time:.1f}' if r.rendezvous else '-'} | {e[0]:.3g} "
                  f"| {e[1]:.2g} | {e[2]:.2g} | {held:.2f} | {'yes' if met else 'NO'} |",
                  flush=True)
            print(f"  ({args.engine} engine, wall {time.perf_counter() - wall:.1f} s, "
                  f"load {os.getloadavg()[0]:.1f})", file=sys.stderr)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
