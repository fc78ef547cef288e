#!/usr/bin/env python3
"""A minimal FMI 2.0 host on fmpy that replays a list of FMI calls, one process per list.

It imports fmpy and nothing of this project, so that what it shows is what any fmpy
host sees: the tests run it for the calls that could crash a host and in a clean
environment (``tests/fmu_support.py``), the stress script as its child processes
(``stress_fmu_processes.py``).  The list comes as JSON on stdin (too long for a
command line): ``{"actions": [[op, instance, args...], ...]}`` with the ops ``load``
(path of the FMU or its model description, unzipped folder), ``init`` (setup and enter
Initialization Mode), ``set`` ({name: value}), ``exit``, ``step`` (time, step size),
``get`` ([names], Real), ``reset``, ``terminate`` and ``free``.  It prints one JSON
line: each call's status (``"ok"`` or the FMI status it raised) and value, the log
messages ([status, text]) and where ``plant_models``, ``guidance_fmu`` and
``pythonfmu`` were imported from (None: not imported), then ``SURVIVED``.
"""
import json, math, sys
from fmpy import read_model_description, calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE)

spec = json.load(sys.stdin)  # the action list (too long for a command line)
messages = []
def logger(env, inst, status, category, message):
    messages.append([status, message.decode("utf-8", "replace")])
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(logger)
cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
slaves = {}
mds = {}
results = []
for action in spec["actions"]:
    op, key, args = action[0], action[1], action[2:]
    status = "ok"
    value = None
    try:
        if op == "load":
            mds[key] = read_model_description(args[0])
            md = mds[key]
            s = FMU2Slave(guid=md.guid, unzipDirectory=args[1],
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=key)
            s.instantiate(callbacks=cb, loggingOn=True)
            slaves[key] = s
        else:
            s, md = slaves[key], mds[key]
            vr = {v.name: v.valueReference for v in md.modelVariables}
            types = {v.name: v.type for v in md.modelVariables}
            if op == "init":
                s.setupExperiment(startTime=0.0)
                s.enterInitializationMode()
            elif op == "set":
                for name, v in args[0].items():
                    if types[name] == "Integer":
                        s.setInteger([vr[name]], [int(v)])
                    else:
                        s.setReal([vr[name]], [float(v)])
            elif op == "exit":
                s.exitInitializationMode()
            elif op == "step":
                s.doStep(args[0], args[1])
            elif op == "get":
                value = list(s.getReal([vr[n] for n in args[0]]))
            elif op == "reset":
                s.reset()
            elif op == "terminate":
                s.terminate()
            elif op == "free":
                s.freeInstance()
            else:
                raise ValueError(op)
    except FMICallException as e:
        status = e.status
    results.append({"op": op, "status": status, "value": value})
print(json.dumps({"results": results, "messages": messages,
                  "plant_models": getattr(sys.modules.get("plant_models"), "__file__", None),
                  "guidance_fmu": getattr(sys.modules.get("guidance_fmu"), "__file__", None),
                  "pythonfmu": getattr(sys.modules.get("pythonfmu"), "__file__", None)}))
print("SURVIVED")
