"""The master's access to FMI 3.0 FMUs (cosim/slave.py; fmpy's FMU3Slave): the FMI
version of each instance is read from its model description, so an FMI 3.0 instance in
a system of FMI 2.0 ones flies the same rows, bit for bit, in both step loops (the C
loop calls fmi3SetFloat64, fmi3DoStep, fmi3GetFloat64 and fmi3GetInt32); the
``--fmi-version`` option and the API's ``fmi_version`` and their errors; both step
loops make the same FMI 3.0 calls on Tracer (tests/native/tracer_fmu.c built as FMI
3.0: Float64, Int32 and Boolean outputs, failures and terminateSimulation on request).
The whole system in FMI 3.0: test_fmi3_system.py.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner
from fmpy import read_model_description

import cosim
from cosim import api, cli, scenario, slave, stepper_library, system
from cosim.master import Master

@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    """The session's FMUs (both FMI versions) in one folder, stamped with the sources'
    fingerprint: not built again."""
    from fmu_support import prebuilt_fmu_dir

    return prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("fmi3") / "fmus")


def invoke(*args):
    res = CliRunner().invoke(cli.main, [str(a) for a in args], catch_exceptions=False)
    return res.exit_code, res.output


def short(name: str, stop_time: float, **changes):
    """Shipped scenario ``name``'s case, flown to ``stop_time``."""
    return dataclasses.replace(scenario.load(name).case, stop_time=stop_time, **changes)


def columns_of(case, fmu_dir, fmi: int, loop: str, monkeypatch) -> dict:
    monkeypatch.setenv(stepper_library.LOOP_ENV, loop)
    result = api.simulate(case, fmu_dir=fmu_dir, build=False, fmi_version=fmi)
    assert result.error is None, result.error
    return result.columns


# --- the layer on its own -----------------------------------------------------------------
def test_the_version_and_the_kinds_come_from_the_model_description(fmu_dir):
    md2 = read_model_description(str(system.fmu_file(fmu_dir, "RendezvousGuidance", 2)))
    md3 = read_model_description(str(system.fmu_file(fmu_dir, "RendezvousGuidance", 3)))
    assert (slave.version_of(md2), slave.version_of(md3)) == (2, 3)
    kinds2 = {v.name: slave.kind_of(v) for v in md2.modelVariables}
    kinds3 = {v.name: slave.kind_of(v) for v in md3.modelVariables}
    assert kinds2["mode"] == kinds3["mode"] == slave.INT          # Integer / Int32
    assert kinds2["range"] == kinds3["range"] == slave.FLOAT      # Real / Float64
    assert {v.type for v in md3.modelVariables} >= {"Float64", "Int32"}
    with pytest.raises(ValueError, match="fmiVersion '1.0'"):
        slave.version_of(dataclasses.make_dataclass("MD", [("fmiVersion", str)])("1.0"))


def test_an_fmi3_guidance_among_fmi2_fmus_flies_the_fmi2_rows_in_both_loops(fmu_dir,
                                                                           monkeypatch):
    case = short("fig2", 30.0)
    reference = columns_of(case, fmu_dir, 2, "c", monkeypatch)
    comps = system.components(case, fmu_dir)
    assert comps[0].name == "guidance"
    comps[0] = dataclasses.replace(
        comps[0], fmu=system.fmu_file(fmu_dir, "RendezvousGuidance", 3))
    for loop in ("c", "python"):
        monkeypatch.setenv(stepper_library.LOOP_ENV, loop)
        with Master(comps, system.connections(case), step=case.step) as m:
            result = system.run(case, m)
            assert m.step_loop == loop, m.step_loop_why
            assert m._instances["guidance"].slave.version == 3
            assert m._instances["receiver"].slave.version == 2
        assert result.error is None
        assert result.columns == reference, loop


# --- the option and its errors ------------------------------------------------------------
@pytest.mark.parametrize("command", ["run", "export-ssp", "sweep", "bench"])
def test_each_command_that_flies_the_fmus_takes_fmi_version(command):
    code, out = invoke(command, "--help")
    assert code == 0
    assert "--fmi-version [2|3]" in out and "[default: 2]" in out
    code, out = invoke(command, "fig2", "--fmi-version", "4")
    assert code == 2 and "--fmi-version" in out and "'4' is not one of '2', '3'" in out


def test_the_api_refuses_an_fmi_version_it_does_not_run():
    with pytest.raises(ValueError, match=r"fmi_version = 4 is out of range: must be 2 or 3"):
        cosim.run("fig2", fmi_version=4)
    with pytest.raises(TypeError, match=r"fmi_version = '3' must be an integer: 2 or 3"):
        cosim.run("fig2", fmi_version="3")


def test_a_missing_fmi3_build_is_named_with_what_to_do(fmu_dir, tmp_path):
    only2 = tmp_path / "fmus"
    only2.mkdir()
    for f in fmu_dir.glob("*.fmu"):
        if not f.stem.endswith("Fmi3"):
            shutil.copy2(f, only2 / f.name)
    with pytest.raises(system.MissingFmu) as err:
        cosim.run("fig2", fmu_dir=only2, build=False, fmi_version=3)
    text = str(err.value)
    assert f"{only2 / 'RendezvousGuidanceFmi3.fmu'}, the FMI 3.0 build of RendezvousGuidance, " \
           f"is not there" in text
    assert f"'rendezvous build --fmus {only2}'" in text and "--fmi-version 2" in text


# --- both step loops on an FMI 3.0 FMU in plain C (tests/native/tracer_fmu.c) -------------
FMI3_CALLS = {"fmi3SetFloat64": 1, "fmi3DoStep": 2, "fmi3GetFloat64": 3, "fmi3GetInt32": 4,
              "fmi3GetBoolean": 5}


def _fmi3_description() -> str:
    from test_master_loop import _VARIABLES, GUID

    types = {"<Real": "Float64", "<Integer": "Int32", "<Boolean": "Boolean"}
    rows = [f'    <Float64 name="time" valueReference="100" causality="independent" '
            f'variability="continuous"/>']
    for name, vr, causality, variability, element in _VARIABLES + [
            ("terminate_step", 12, "parameter", "fixed", '<Integer start="-1"/>')]:
        tag = next(t for k, t in types.items() if element.startswith(k))
        start = element.split('start="', 1)[1].split('"', 1)[0] if "start=" in element else None
        attrs = f' start="{start}"' if start is not None else ""
        initial = ' initial="exact"' if causality == "parameter" else ""
        rows.append(f'    <{tag} name="{name}" valueReference="{vr}" causality="{causality}" '
                    f'variability="{variability}"{initial}{attrs}/>')
    outputs = "".join(f'<Output valueReference="{v[1]}"/>' for v in _VARIABLES
                      if v[2] == "output")
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiModelDescription fmiVersion="3.0" modelName="Tracer" '
            f'instantiationToken="{GUID}">\n'
            f'  <CoSimulation modelIdentifier="Tracer"/>\n'
            f'  <ModelVariables>\n' + "\n".join(rows) + '\n  </ModelVariables>\n'
            f'  <ModelStructure>{outputs}</ModelStructure>\n'
            f'</fmiModelDescription>\n')


@pytest.fixture(scope="module")
def tracer3(tmp_path_factory) -> Path:
    """Tracer.fmu as FMI 3.0 (tracer_fmu.c compiled with -DTRACER_FMI3)."""
    from test_master_loop import make_tracer

    return make_tracer(tmp_path_factory.mktemp("tracer3"), _fmi3_description(),
                       "x86_64-linux", "-DTRACER_FMI3")


@pytest.mark.parametrize("coupling", ["jacobi", "gauss-seidel"])
def test_both_loops_make_the_same_fmi3_calls_and_results(tracer3, tmp_path, coupling):
    from test_master_loop import ORDERS, run_tracer

    c_res, c_trace, c_seen, _ = run_tracer(tracer3, tmp_path, "c", ORDERS[coupling])
    py_res, py_trace, py_seen, _ = run_tracer(tracer3, tmp_path, "python", ORDERS[coupling])
    assert c_res.error is None and c_res.steps == 30
    assert c_trace == py_trace and c_res.columns == py_res.columns and c_seen == py_seen
    calls = {line.split()[1] for line in c_trace}
    assert set(FMI3_CALLS) <= calls and not any(c.startswith("fmi2") for c in calls)
    # the Int32 and Boolean outputs arrive as floats, and really change
    assert c_res.columns["a.positive"][:5] == [1.0, 1.0, 1.0, 0.0, 0.0]
    assert c_res.columns["a.count"] == [float(n) for n in range(31)]
    assert "a fmi3EnterInitializationMode 0" in c_trace


@pytest.mark.parametrize("call", list(FMI3_CALLS))
def test_a_failing_fmi3_call_stops_both_loops_with_the_same_failure(tracer3, tmp_path, call):
    from test_master_loop import STEP, run_tracer

    fail = {"fail_call": FMI3_CALLS[call], "fail_step": 3, "fail_status": 3}
    c_res, c_trace, _, _ = run_tracer(tracer3, tmp_path, "c", **fail)
    py_res, py_trace, _, _ = run_tracer(tracer3, tmp_path, "python", **fail)
    assert c_trace == py_trace and c_res.columns == py_res.columns
    assert c_res.error == py_res.error and "status 3 (ERROR)" in c_res.error
    assert c_res.failure.instance == "a" and c_res.failure.call.startswith(call)
    assert f"{call} fails as asked (count 3)" in c_res.error     # a's own log message
    if call == "fmi3DoStep":
        assert c_res.failure.call == f"fmi3DoStep at t = {3 * STEP:.6g} s"


def test_an_fmi3_step_that_asks_to_terminate_ends_the_run_in_both_loops(tracer3, tmp_path):
    from test_master_loop import STEP, run_tracer

    c_res, c_trace, _, _ = run_tracer(tracer3, tmp_path, "c", terminate_step=4)
    py_res, py_trace, _, _ = run_tracer(tracer3, tmp_path, "python", terminate_step=4)
    assert c_trace == py_trace and c_res.error == py_res.error
    assert c_res.steps == 4 and c_res.columns == py_res.columns
    assert c_res.error.startswith(f"FMU instance 'a' failed in fmi3DoStep at t = "
                                  f"{4 * STEP:.6g} s: status 2 (DISCARD)")
