"""The FMUs in a native FMI host: a C program with no Python and an empty
environment, that loads each FMU binary with dlopen(RTLD_NOW | RTLD_LOCAL) as FMI
Library does (``tests/native/fmi2_host.c``, compiled here with the machine's C
compiler).  Its results must equal fmpy's for the same calls."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import pytest

from cosim import scenario, system
from fmpy_rows import output_rows
from fmu_support import FMU_NAMES

TYPES = {"Real": "R", "Integer": "I", "Boolean": "B"}


def _binary(fmu) -> str:
    return str(Path(fmu.dir) / "binaries" / "linux64" / f"{fmu.md.coSimulation.modelIdentifier}.so")


def _uri(fmu) -> str:
    return (Path(fmu.dir) / "resources").as_uri()


def run_host(host, plan_lines, tmp_path, env=None):
    plan = tmp_path / "plan.tsv"
    plan.write_text("\n".join("\t".join(str(x) for x in line) for line in plan_lines) + "\n")
    proc = subprocess.run([str(host), str(plan)], capture_output=True, text=True,
                          env={} if env is None else env, timeout=600)
    rows = [[float(x) for x in line.split("\t")[1:]]
            for line in proc.stdout.splitlines() if line.startswith("row")]
    other = [line for line in proc.stdout.splitlines() if not line.startswith("row")]
    return proc, rows, other


# --------------------------------------------------------------- one FMU at a time
#: Fixed inputs per FMU (everything else at its start value).
INPUTS = {
    "PointMassAircraft": {"heading_rate_cmd": 0.01, "acceleration_cmd": 0.3, "wind_north": 5.0},
    "JSBSimAircraft": {"heading_rate_cmd": 0.01, "acceleration_cmd": 0.3, "wind_north": 5.0},
    "WindField": {"north": 100.0, "east": -2000.0},
    "FlightPlan": {},
    "RendezvousGuidance": {"receiver_north": 3000.0, "receiver_east": -9000.0,
                           "tanker_north": 0.0, "tanker_east": 0.0,
                           "tanker_v_north": 204.0, "receiver_v_east": 220.0,
                           "tanker_heading": 0.0, "receiver_heading": math.pi / 2},
    "Datalink": {"true_north": 100.0, "true_east": -2000.0, "true_v_north": 204.0,
                 "true_airspeed": 204.0, "true_turn_rate": 0.01},
}
STEPS, H = 160, 0.0125


def _fmpy_run(fmu, inputs, steps, h):
    """The host's call sequence, through fmpy (in this process)."""
    return output_rows(fmu.md, fmu.dir, fmu.vr, inputs, steps, h)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmu_runs_in_a_native_host_as_under_fmpy(fmus, host, tmp_path, name):
    fmu = fmus[name]
    inputs = INPUTS[name]
    plan = [["instance", "x", _binary(fmu), fmu.md.guid, _uri(fmu)]]
    plan += [["set", "x", "R", fmu.vr[k], repr(v)] for k, v in inputs.items()]
    plan += [["record", "x", TYPES[v.type], v.valueReference]
             for v in fmu.md.modelVariables if v.causality == "output"]
    plan.append(["run", H, STEPS])
    proc, rows, other = run_host(host, plan, tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert len(rows) == STEPS + 1
    assert all(math.isfinite(v) for r in rows for v in r)
    assert rows == _fmpy_run(fmu, inputs, STEPS, H)
    assert not [line for line in other if line.startswith("failed")], other


def test_no_usable_python_fails_instantiate_cleanly_with_the_reason(fmus, host, tmp_path):
    fmu = fmus["WindField"]
    missing = "/nonexistent/libpython3.11.so.1.0"
    plan = [["instance", "x", _binary(fmu), fmu.md.guid, _uri(fmu)], ["run", H, 1]]
    proc, rows, other = run_host(host, plan, tmp_path,
                                 env={"RENDEZVOUS_FMU_PYTHON_LIBRARY": missing})
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)   # not a signal
    assert "failed\tfmi2Instantiate\tx" in proc.stdout
    log = "\n".join(line for line in other if line.startswith("log"))
    assert "no usable Python runtime" in log and missing in log
    assert "RENDEZVOUS_FMU_PYTHON_LIBRARY" in log and "rendezvous_runtime.cfg" in log
    assert rows == []


def test_wrong_guid_fails_instantiate_in_a_native_host(fmus, host, tmp_path):
    fmu = fmus["FlightPlan"]
    plan = [["instance", "x", _binary(fmu), "{not-the-guid}", _uri(fmu)], ["run", H, 1]]
    proc, _, other = run_host(host, plan, tmp_path)
    assert proc.returncode == 2
    assert any("GUID {not-the-guid} does not match" in line for line in other), other


# --------------------------------------------------------- the Fig. 2 system in C
def system_plan(case, fmu_dir, fmus, columns):
    """The C host's plan for ``case``'s system built from ``fmu_dir`` (``fmus``: name ->
    BuiltFmu of those files): every instance with
    its parameters, the connections in the order the master passes them on in
    Initialization Mode (the host does that once, before the exits), and a record of
    each recorded variable in ``columns``; with those recorded names."""
    master = system.build_master(case, fmu_dir)
    by_path = {str(Path(f.path).resolve()): f for f in fmus.values()}
    plan = []
    for comp in master.components:
        fmu = by_path[str(Path(comp.fmu).resolve())]
        plan.append(["instance", comp.name, _binary(fmu), fmu.md.guid, _uri(fmu)])
        for key, value in comp.parameters.items():
            v = fmu.vars[key]
            text = repr(float(value)) if v.type == "Real" else str(int(value))
            plan.append(["set", comp.name, TYPES[v.type], v.valueReference, text])

    def ref(name):
        inst, var = name.split(".", 1)
        comp = next(c for c in master.components if c.name == inst)
        v = by_path[str(Path(comp.fmu).resolve())].vars[var]
        return [inst, TYPES[v.type], v.valueReference]

    for stage in master.initialization_plan():
        assert not stage.loop
        for source in stage.outputs:
            for target in stage.targets[source]:
                plan.append(["connect", *ref(source), *ref(target)[::2]])
    assert sum(1 for line in plan if line[0] == "connect") == len(master.connections)
    recorded = [r for r in system.recorded(case) if r in columns]
    plan += [["record", *ref(r)] for r in recorded]
    return plan, recorded

def test_fig2_system_in_a_native_host_equals_the_fmpy_master(fmus, host, tmp_path):
    """Six instances of four FMUs in one process without Python, Jacobi at 80 Hz, to
    rendezvous: the same guidance commands and aircraft states as the fmpy master."""
    fmu_dir = Path(fmus["WindField"].path).parent
    case = scenario.load("fig2").case
    reference = system.simulate_fmus(case, fmu_dir)
    assert reference.rendezvous and reference.error is None
    plan, recorded = system_plan(case, fmu_dir, fmus, reference.columns)
    assert any(r.startswith("guidance.") for r in recorded)
    plan.append(["run", case.step, reference.steps])
    proc, rows, other = run_host(host, plan, tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert len(rows) == reference.steps + 1 == len(reference.columns["time"])
    for j, name in enumerate(recorded):
        assert [r[j] for r in rows] == reference.columns[name], name
    # the end state the fmpy run declared rendezvous with is the native host's too:
    # within the note's 19 ft, 0.01 deg, 0.7 ft/s
    assert reference.final["distance"] <= 19 * 0.3048
    assert reference.final["heading_error"] <= math.radians(0.01)
    assert reference.final["airspeed_error"] <= 0.7 * 0.3048
