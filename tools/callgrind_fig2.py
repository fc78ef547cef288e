"""Instructions per communication step of Fig. 2 under valgrind's callgrind, start-up
cancelled: the difference of a long and a short run, divided by the steps between them.

    python tools/callgrind_fig2.py [--engine fmi|reference] [--plant point-mass|jsbsim]
                                   [--short 5] [--long 25] [--fmus fmus]
                                   [--fmi-version 2|3]

Each run is one fresh interpreter under ``valgrind --tool=callgrind`` flying the
shipped fig2 scenario to ``--short`` and to ``--long`` seconds (the case's stop time;
the FMUs must be built).  Instruction counts do not depend on the machine's load, so
they are the before/after measure of docs/results.md's Speed section (with
``PYTHONHASHSEED=0``, so that two runs of the same code count the same).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile

CHILD = r"""
import dataclasses, sys
from cosim import api
sc = api.load("fig2")
case = dataclasses.replace(sc.case, stop_time=float(sys.argv[1]), plant=sys.argv[3])
r = api.simulate(case, sys.argv[2], fmu_dir=sys.argv[4], build=False,
                 fmi_version=int(sys.argv[5]))
print("STEPS", len(r.columns["time"]) - 1 if isinstance(r.columns, dict) else -1)
"""


def instructions(stop: float, engine: str, plant: str, fmus: str,
                 fmi: int = 2) -> tuple[int, str]:
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "cg.out")
        # a fixed hash seed: the same dict layouts in every run (string hashing is
        # randomised per process otherwise, which moves the count by ~1%)
        env = dict(os.environ, PYTHONHASHSEED="0")
        proc = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                               sys.executable, "-c", CHILD, str(stop), engine, plant, fmus,
                               str(fmi)],
                              capture_output=True, text=True, env=env)
        m = re.search(r"Collected : (\d+)", proc.stderr)
        if proc.returncode != 0 or m is None:
            raise SystemExit(f"the run under callgrind failed:\n{proc.stdout}\n{proc.stderr[-3000:]}")
        steps = re.search(r"STEPS (-?\d+)", proc.stdout)
        return int(m.group(1)), steps.group(1) if steps else "?"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--engine", default="fmi", choices=("fmi", "reference"))
    p.add_argument("--plant", default="point-mass", choices=("point-mass", "jsbsim"))
    p.add_argument("--short", type=float, default=5.0)
    p.add_argument("--long", type=float, default=25.0)
    p.add_argument("--fmus", default="fmus")
    p.add_argument("--fmi-version", type=int, default=2, choices=(2, 3),
                   help="the FMI version of the FMUs flown (fmi engine)")
    a = p.parse_args()
    short, s_steps = instructions(a.short, a.engine, a.plant, a.fmus, a.fmi_version)
    long, l_steps = instructions(a.long, a.engine, a.plant, a.fmus, a.fmi_version)
    try:
        steps = int(l_steps) - int(s_steps)
    except ValueError:
        raise SystemExit(f"step counts unknown ({s_steps}, {l_steps})")
    print(f"{a.engine} {a.plant} FMI {a.fmi_version}: {short:,} instructions to {a.short:g} s ({s_steps} steps), "
          f"{long:,} to {a.long:g} s ({l_steps} steps): "
          f"{(long - short) / steps:,.0f} instructions per step")


if __name__ == "__main__":
    main()
