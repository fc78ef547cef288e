"""The master's two step loops: the C loop (cosim/native/stepper.c, one ctypes call per
communication step) and the Python loop it falls back to make the same FMI calls with
the same values in the same order, give the same results and fail the same way.

Most tests run Tracer (tests/native/tracer_fmu.c), a plain-C FMU that writes every
FMI call it gets to a trace file, has Real, Integer and Boolean outputs and fails or
warns on request; one runs the project's FMUs (fig. 2, whose guidance has an Integer
output)."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import zipfile
from pathlib import Path

import pytest

from cosim import master as master_mod, scenario, stepper_library, system
from cosim.master import Component, Connection, Master

HERE = Path(__file__).resolve().parent
GUID = "{7ad2c8a4-0a51-4d8f-9d3e-tracer000001}"
STEP = 0.125
CALL_CODES = {"fmi2SetReal": 1, "fmi2DoStep": 2, "fmi2GetReal": 3, "fmi2GetInteger": 4,
              "fmi2GetBoolean": 5}

_VARIABLES = [  # name, valueReference, causality, variability, element
    ("u", 0, "input", "continuous", '<Real start="0.0"/>'),
    ("v", 1, "input", "continuous", '<Real start="0.0"/>'),
    ("x", 2, "output", "continuous", "<Real/>"),
    ("y", 3, "output", "continuous", "<Real/>"),
    ("count", 4, "output", "discrete", "<Integer/>"),
    ("positive", 5, "output", "discrete", "<Boolean/>"),
    ("x0", 6, "parameter", "fixed", '<Real start="0.0"/>'),
    ("a", 7, "parameter", "fixed", '<Real start="0.5"/>'),
    ("fail_call", 8, "parameter", "fixed", '<Integer start="0"/>'),
    ("fail_step", 9, "parameter", "fixed", '<Integer start="-1"/>'),
    ("fail_status", 10, "parameter", "fixed", '<Integer start="3"/>'),
    ("warn_step", 11, "parameter", "fixed", '<Integer start="-1"/>'),
]


def _description() -> str:
    variables = []
    for name, vr, causality, variability, element in _VARIABLES:
        initial = ' initial="exact"' if causality == "parameter" else ""
        variables.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" '
                         f'causality="{causality}" variability="{variability}"{initial}>'
                         f'{element}</ScalarVariable>')
    outputs = "".join(f'<Unknown index="{k + 1}"/>' for k, v in enumerate(_VARIABLES)
                      if v[2] == "output")
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiModelDescription fmiVersion="2.0" modelName="Tracer" guid="{GUID}">\n'
            f'  <CoSimulation modelIdentifier="Tracer"/>\n'
            f'  <ModelVariables>\n' + "\n".join(variables) + '\n  </ModelVariables>\n'
            f'  <ModelStructure><Outputs>{outputs}</Outputs></ModelStructure>\n'
            f'</fmiModelDescription>\n')


def make_tracer(out: Path, description: str, platform: str, *flags: str) -> Path:
    """Tracer.fmu in ``out``: tracer_fmu.c compiled (with ``flags``) by the compiler the
    FMU build uses, beside the model description given."""
    from fmus.binary import find_compiler

    lib = out / "Tracer.so"
    subprocess.run([find_compiler(), "-shared", "-fPIC", "-O2", *flags, "-o", str(lib),
                    str(HERE / "native" / "tracer_fmu.c")], check=True)
    fmu = out / "Tracer.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", description)
        z.write(lib, f"binaries/{platform}/Tracer.so")
    return fmu


@pytest.fixture(scope="module")
def tracer(tmp_path_factory) -> Path:
    """Tracer.fmu as FMI 2.0."""
    return make_tracer(tmp_path_factory.mktemp("tracer"), _description(), "linux64")


#: a <-> b in both directions, and a third instance fed by a (a Gauss-Seidel order
#: where c comes first reads a's outputs of the step before)
CONNECTIONS = [Connection("b.y", "a.u"), Connection("a.x", "b.u"), Connection("a.y", "b.v"),
               Connection("a.x", "c.u")]
RECORD = [f"{i}.{v}" for i in "abc" for v in ("x", "y", "count", "positive")]
WATCH = ["b.x", "a.count", "c.positive"]


def run_tracer(tracer, tmp_path, loop, order=None, stop_time=5.0, **a_parameters):
    """Run a, b, c (Tracer) in the master with ``loop`` ("c" or "python") forced;
    returns (result, the trace lines, the watched values each step, the instances'
    logs)."""
    trace = tmp_path / f"trace_{loop}_{len(os.listdir(tmp_path))}.txt"
    comps = [Component("a", tracer, {"x0": 1.0, "a": 0.5, **a_parameters}),
             Component("b", tracer, {"x0": -2.0, "a": 0.25}),
             Component("c", tracer, {"x0": 0.0, "a": 2.0})]
    seen = []

    def stop(t, watched):
        seen.append((t, dict(watched)))
        return watched["a.count"] >= 30

    env = {"TRACER_FMU_TRACE": str(trace),
           stepper_library.LOOP_ENV: "python" if loop == "python" else "c"}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        with Master(comps, CONNECTIONS, step=STEP, order=order) as m:
            res = m.run(stop_time, record=RECORD, watch=WATCH, stop_condition=stop)
            logs = {name: list(inst.log) for name, inst in m._instances.items()}
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    assert m.step_loop == loop
    assert (m.step_loop_why == f"the C loop is not available: {stepper_library.LOOP_ENV}=python"
            if loop == "python" else m.step_loop_why.startswith("C, "))
    return res, trace.read_text().splitlines(), seen, logs


ORDERS = {"jacobi": None, "gauss-seidel": ["c", "a", "b"]}


@pytest.mark.parametrize("coupling", list(ORDERS))
def test_c_and_python_loops_make_the_same_calls_and_results(tracer, tmp_path, coupling):
    order = ORDERS[coupling]
    c_res, c_trace, c_seen, _ = run_tracer(tracer, tmp_path, "c", order)
    py_res, py_trace, py_seen, _ = run_tracer(tracer, tmp_path, "python", order)
    assert c_res.error is None and c_res.stopped and c_res.steps == 30
    assert c_trace == py_trace                  # every call, every value, in order
    assert c_res.columns == py_res.columns
    assert c_seen == py_seen                    # what the stop condition saw
    assert (c_res.steps, c_res.sim_time, c_res.stopped) == \
        (py_res.steps, py_res.sim_time, py_res.stopped)
    # the Integer and Boolean outputs arrive as floats, and really change
    assert c_res.columns["a.positive"][:5] == [1.0, 1.0, 1.0, 0.0, 0.0]
    assert set(c_res.columns["c.positive"]) == {0.0, 1.0}
    assert c_res.columns["a.count"] == [float(n) for n in range(31)]
    # the order of one step's calls is the coupling's
    first = next(i for i, line in enumerate(c_trace) if "fmi2DoStep" in line)
    start = max(i for i in range(first) if "fmi2SetReal" not in c_trace[i]) + 1
    step = [" ".join(line.split()[:2]) for line in c_trace[start:start + 12]]
    if coupling == "jacobi":
        assert step == ["a fmi2SetReal", "b fmi2SetReal", "c fmi2SetReal",
                        "a fmi2DoStep", "b fmi2DoStep", "c fmi2DoStep",
                        "a fmi2GetReal", "a fmi2GetInteger", "a fmi2GetBoolean",
                        "b fmi2GetReal", "b fmi2GetInteger", "b fmi2GetBoolean"]
    else:
        assert step[:8] == ["c fmi2SetReal", "c fmi2DoStep", "c fmi2GetReal",
                            "c fmi2GetInteger", "c fmi2GetBoolean",
                            "a fmi2SetReal", "a fmi2DoStep", "a fmi2GetReal"]


@pytest.mark.parametrize("call", list(CALL_CODES))
@pytest.mark.parametrize("coupling", list(ORDERS))
def test_a_failing_call_stops_the_step_there_with_the_same_failure(tracer, tmp_path, call,
                                                                    coupling):
    """Instance a returns fmi2Error from ``call`` after 3 steps: both loops make the
    same calls up to it and none after (but terminate and free), and report the same
    FMUFailure with what was recorded before."""
    order = ORDERS[coupling]
    fail = {"fail_call": CALL_CODES[call], "fail_step": 3, "fail_status": 3}
    c_res, c_trace, _, _ = run_tracer(tracer, tmp_path, "c", order, **fail)
    py_res, py_trace, _, _ = run_tracer(tracer, tmp_path, "python", order, **fail)
    assert c_trace == py_trace
    assert c_res.error == py_res.error and c_res.error is not None
    assert c_res.columns == py_res.columns
    assert c_res.steps == py_res.steps
    f = c_res.failure
    assert (f.instance, f.call) == (py_res.failure.instance, py_res.failure.call)
    assert f.instance == "a" and f.call.startswith(call)
    assert "status 3 (ERROR)" in c_res.error
    assert f"{call} fails as asked (count 3)" in c_res.error   # a's own log, in the error
    if call == "fmi2DoStep":
        assert f.call == f"fmi2DoStep at t = {3 * STEP:.6g} s"
    # the failing call is a's last step call: after it only the clean-up
    last = max(i for i, line in enumerate(c_trace) if line.startswith(f"a {call}"))
    assert all(line.split()[1] in ("fmi2Terminate", "fmi2FreeInstance")
               for line in c_trace[last + 1:])


def test_a_fatal_status_is_reported_as_fatal_and_a_warning_passes(tracer, tmp_path):
    fatal = {"fail_call": 2, "fail_step": 0, "fail_status": 4}
    c_res, _, _, _ = run_tracer(tracer, tmp_path, "c", **fatal)
    py_res, _, _, _ = run_tracer(tracer, tmp_path, "python", **fatal)
    assert c_res.error == py_res.error and "status 4 (FATAL)" in c_res.error
    assert c_res.columns["time"] == [0.0]
    c_res, c_trace, _, c_logs = run_tracer(tracer, tmp_path, "c", warn_step=2)
    py_res, py_trace, _, py_logs = run_tracer(tracer, tmp_path, "python", warn_step=2)
    assert c_res.error is None and c_res.steps == 30 and c_trace == py_trace
    assert c_logs == py_logs and c_logs["a"] == ["[WARNING] a warning at count 2"]
    assert c_res.columns == py_res.columns


def test_the_python_loop_steps_where_the_library_cannot_be_had(tracer, tmp_path,
                                                                monkeypatch):
    """No compiler: the master runs its Python loop, with the same results, and
    stepper_library.unavailable() says why."""
    monkeypatch.setattr(stepper_library, "_LOADED", {})
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.delenv(stepper_library.LOOP_ENV, raising=False)
    assert stepper_library.library() is None
    assert "no-such-cc" in stepper_library.unavailable()
    assert not (tmp_path / "cache" / "rendezvous-fmi" / stepper_library.library_name()).exists()
    comps = [Component("a", tracer, {"x0": 1.0}), Component("b", tracer, {"x0": -2.0}),
             Component("c", tracer)]
    with Master(comps, CONNECTIONS, step=STEP) as m:
        fallback = m.run(2.0, record=RECORD)
    assert m.step_loop == "python" and "no-such-cc" in m.step_loop_why
    monkeypatch.setattr(stepper_library, "_LOADED", {})
    monkeypatch.delenv("CC")
    assert stepper_library.library() is not None     # compiled into the new cache folder
    assert (tmp_path / "cache" / "rendezvous-fmi" / stepper_library.library_name()).is_file()
    with Master(comps, CONNECTIONS, step=STEP) as m:
        native = m.run(2.0, record=RECORD)
    assert m.step_loop == "c"
    assert m.step_loop_why == f"C, {tmp_path / 'cache' / 'rendezvous-fmi' / stepper_library.library_name()}"
    assert native.columns == fallback.columns and len(native.columns["time"]) == 17


def test_an_instance_the_c_loop_cannot_step_makes_the_run_use_the_python_loop(
        tracer, tmp_path, monkeypatch):
    """An instance whose FMI functions are not a loaded library's bare ones (here: one
    made to look so) cannot go to C: the whole run steps in Python."""
    real = master_mod._Instance.native_spec
    monkeypatch.setattr(master_mod._Instance, "native_spec",
                        lambda self, *a: None if self.name == "b" else real(self, *a))
    comps = [Component("a", tracer, {"x0": 1.0}), Component("b", tracer, {"x0": -2.0}),
             Component("c", tracer)]
    with Master(comps, CONNECTIONS, step=STEP) as m:
        res = m.run(1.0, record=RECORD)
    assert m.step_loop == "python" and res.error is None and len(res.columns["time"]) == 9
    assert m.step_loop_why == "instance b's FMI functions are not those of a loaded library"


def test_the_library_is_compiled_once_per_source_and_never_left_half_written(tmp_path,
                                                                            monkeypatch):
    first = stepper_library.compile_library(tmp_path)
    stamp = first.stat().st_mtime_ns
    assert stepper_library.compile_library(tmp_path) == first and first.stat().st_mtime_ns == stamp
    changed = tmp_path / "src" / "stepper.c"
    changed.parent.mkdir()
    changed.write_text(stepper_library.SOURCE.read_text() + "\n/* changed */\n")
    monkeypatch.setattr(stepper_library, "SOURCE", changed)
    second = stepper_library.compile_library(tmp_path)
    assert second != first and second.is_file()
    changed.write_text("this is not C\n")
    with pytest.raises(RuntimeError, match="compiling the master's step loop failed"):
        stepper_library.compile_library(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == \
        sorted([first.name, second.name, first.name + ".sha256",
                second.name + ".sha256"])       # no partial file left


@pytest.mark.parametrize("coupling", list(ORDERS))
def test_the_project_fmus_give_the_same_columns_in_both_loops(fmus, tmp_path_factory,
                                                              monkeypatch, coupling):
    """Fig. 2's first 20 s through the project's FMUs (the guidance's Integer output
    ``mode`` among the recorded ones), C loop against Python loop: equal, bit for bit."""
    from fmu_support import prebuilt_fmu_dir

    fmu_dir = prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("loop") / "fmus")
    case = dataclasses.replace(scenario.load("fig2").case, stop_time=20.0)
    order = None if coupling == "jacobi" else system.GAUSS_SEIDEL_ORDER
    runs = {}
    for loop in ("c", "python"):
        monkeypatch.setenv(stepper_library.LOOP_ENV, loop)
        with system.build_master(case, fmu_dir, order=order) as m:
            runs[loop] = system.run(case, m)
            assert m.step_loop == loop
    assert runs["c"].columns == runs["python"].columns
    assert len(runs["c"].columns["time"]) == 1601
    # read by fmi2GetInteger: PN (1) from the first row on (the law's mode at t = 0;
    # the output's start value is 0)
    assert set(runs["c"].columns["guidance.mode"]) == {1.0}


def test_the_library_links_no_python_and_build_reports_it(tmp_path, monkeypatch):
    lib = stepper_library.compile_library(tmp_path)
    needed = subprocess.run(["readelf", "-d", str(lib)], capture_output=True,
                            text=True).stdout
    assert "NEEDED" in needed and "libpython" not in needed
    symbols = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True,
                             text=True).stdout.split()
    assert {"rfmi_stepper_new", "rfmi_stepper_step"} <= set(symbols)
    assert not {"write_inputs", "read_outputs"} & set(symbols)    # only the API
    said = stepper_library.prepare()
    assert said.startswith("C, ") and said.endswith(stepper_library.library_name())
    monkeypatch.setenv(stepper_library.LOOP_ENV, "python")
    assert stepper_library.prepare() == \
        "Python (the C loop is not available: RENDEZVOUS_MASTER_LOOP=python)"


def test_concurrent_processes_compile_into_one_library(tmp_path):
    """Two processes (a campaign's workers) finding no library compile at once: both
    load a complete one, and only it is left in the folder."""
    import sys

    code = ("import ctypes, sys; from pathlib import Path; from cosim import stepper_library; "
            "p = stepper_library.compile_library(Path(sys.argv[1])); ctypes.CDLL(str(p)); print(p)")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(3)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], outs
    assert {out.strip() for out, _ in outs} == {str(tmp_path / stepper_library.library_name())}
    assert sorted(p.name for p in tmp_path.iterdir()) == \
        [stepper_library.library_name(), stepper_library.library_name() + ".sha256"]
