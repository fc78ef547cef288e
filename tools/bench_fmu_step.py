"""Per-step cost of one FMU under fmpy: setReal(inputs), doStep, getReal(outputs).

    python tools/bench_fmu_step.py [--fmus DIR] [--name RendezvousGuidance] [--steps N]

Builds the FMUs into a temporary folder unless ``--fmus`` names built ones (for
example FMUs built at another revision, to compare binaries).  Calls the FMI
functions through fmpy's ctypes bindings with preallocated arrays, as the master's
step loop does, and prints the best and median of five repeats in microseconds per
step.  A measurement script, not a test.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from ctypes import c_double, c_uint
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def measure(fmu: Path, steps: int, repeats: int = 5) -> list[float]:
    md = read_model_description(str(fmu))
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vr_in = (c_uint * len(inputs))(*[v.valueReference for v in inputs])
    val_in = (c_double * len(inputs))(*[float(v.start or 0.0) for v in inputs])
    vr_out = (c_uint * len(outputs))(*[v.valueReference for v in outputs])
    val_out = (c_double * len(outputs))()
    set_real, get_real, do_step = s.fmi2SetReal, s.fmi2GetReal, s.fmi2DoStep
    c, h = s.component, 0.0125
    per_step = []
    n = 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            set_real(c, vr_in, len(inputs), val_in)
            do_step(c, n * h, h, 1)
            get_real(c, vr_out, len(outputs), val_out)
            n += 1
        per_step.append((time.perf_counter() - t0) / steps * 1e6)
    s.terminate()
    s.freeInstance()
    return per_step


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fmus", type=Path, help="folder of built FMUs (default: build now)")
    parser.add_argument("--name", default="RendezvousGuidance")
    parser.add_argument("--steps", type=int, default=8000)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.fmus
        if folder is None:
            from fmus.build import build_fmus

            folder = Path(tmp)
            build_fmus(folder, [args.name])
        times = measure(folder / f"{args.name}.fmu", args.steps)
    print(f"{args.name}: {args.steps} steps x {len(times)} repeats; per step (setReal + "
          f"doStep + getReal): best {min(times):.2f} us, median {statistics.median(times):.2f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
