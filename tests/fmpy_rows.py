"""The outputs of one FMI 2.0 FMU under fmpy, step by step: the call sequence of the
native host (``tests/native/fmi2_host.c``) made through fmpy's ``FMU2Slave``, the
reference every other host's rows are compared with.

It imports fmpy and the standard library only, so that it also runs in a Python with
fmpy alone: ``python -I fmpy_rows.py FMU UNZIPPED INPUTS STEPS H`` (``INPUTS`` a JSON
object of Real inputs by name) prints one JSON line, ``[Python version, rows]``, each
value of the rows as its ``repr``.
"""

import json
import sys

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave


def output_rows(md, unzipped, vr, inputs, steps, h):
    """The outputs (Real and Integer, as floats) after initialization and after each of
    ``steps`` doSteps of ``h``, the Real ``inputs`` (name -> value) set in
    initialization mode; ``vr``: the value reference of each name."""
    outs = [v for v in md.modelVariables if v.causality == "output"]
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for name, value in inputs.items():
        s.setReal([vr[name]], [value])
    s.exitInitializationMode()

    def row():
        return [float(s.getReal([v.valueReference])[0]) if v.type == "Real"
                else float(s.getInteger([v.valueReference])[0]) for v in outs]

    rows = [row()]
    for n in range(steps):
        s.doStep(n * h, h)
        rows.append(row())
    s.terminate()
    s.freeInstance()
    return rows


if __name__ == "__main__":
    path, unzipped = sys.argv[1], sys.argv[2]
    md = read_model_description(path)
    rows = output_rows(md, unzipped, {v.name: v.valueReference for v in md.modelVariables},
                       json.loads(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5]))
    print(json.dumps([sys.version.split()[0], [[repr(x) for x in r] for r in rows]]))
