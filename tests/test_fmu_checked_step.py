"""doStep's checks through the FMU binary: each is made once, in the FMU base's
``step``, on the one route every doStep takes (the bridge's ``step`` -> the base's
``step`` -> the script's ``advance``; docs/fmu-binary.md, "One doStep").  What the host sees must be what the slave gives in Python, check by
check: the status, the messages and the values.

CheckedStep.fmu (tests/checked_step_fmu.py) has inputs with every kind of bound, a
maximum step size and a model that fails on demand.  Each case below is flown through
the FMU (fmpy, in this process, the profile hook naming the route's functions each
step runs) and through the slave class itself, in Python, without the binary."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy import extract  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmu_support import BuiltFmu, Instance, PythonCalls  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
H = 0.125
#: the functions of the step route, and those of the routes there used to be
ROUTE = ("step", "advance", "do_step", "_do_step", "do_step_buffered", "step_checked",
         "advance_checked")
#: the route of a doStep that a check rejects, and of one that reaches the model:
#: the base's step, called by the binary (nothing of the bridge), and the model's
REJECTED, ADVANCED = ["step"], ["step", "advance"]
OK, DISCARD, ERROR = 0, 2, 3


@pytest.fixture(scope="module")
def checked_fmu(tmp_path_factory):
    from fmus.build import FmuSpec, build_fmus

    out = tmp_path_factory.mktemp("checked")
    (path,) = build_fmus(out, [FmuSpec("CheckedStep", str(HERE / "checked_step_fmu.py"))])
    return BuiltFmu(path, str(extract(str(path), unzipdir=str(out / "unzipped"))))


@pytest.fixture(scope="module")
def slave_class():
    sys.path.insert(0, str(ROOT / "fmus" / "scripts"))
    sys.path.insert(0, str(HERE))
    try:
        import checked_step_fmu
    finally:
        del sys.path[:2]
    return checked_step_fmu.CheckedStepSlave


def route():
    """The route's functions each doStep inside the block ran, in call order (``with
    route() as calls``: ``calls.names``) of the bridge, the base and the script."""
    return PythonCalls(("rendezvous_fmi_bridge.py", "rendezvous_fmu_base.py",
                        "checked_step_fmu.py"), names=ROUTE)


class PythonSide:
    """The slave class driven as the bridge's Python path drives it."""

    def __init__(self, cls):
        self.slave = cls(instance_name="inst", resources="", visible=False)
        self.slave.setup_experiment(0.0)
        self.slave.enter_initialization_mode()
        self.slave.exit_initialization_mode()
        self.vr = {m.name: m.vr for m in self.slave._meta.values()}

    def set(self, **values):
        self.slave.set_real([self.vr[k] for k in values], [float(v) for v in values.values()])

    def step(self, t, h):
        n = len(self.slave.log_queue)
        try:
            status = OK if self.slave.do_step(t, h) else DISCARD
        except SystemExit:
            status = ERROR
        return status, [(m.status, m.msg) for m in self.slave.log_queue[n:]]

    def values(self):
        return [self.slave._values["y"], self.slave._values["count"]]


class FmuSide:
    def __init__(self, inst):
        self.inst = inst
        inst.initialize()

    def set(self, **values):
        self.inst.set(**values)

    def step(self, t, h):
        n = len(self.inst.messages)
        try:
            self.inst.step(t, h)
            status = OK
        except FMICallException as exc:
            status = exc.status
        return status, [(s, m) for s, _, m in self.inst.messages[n:]]

    def values(self):
        return [self.inst.get(["y"])[0],
                self.inst.slave.getInteger([self.inst.fmu.vr["count"]])[0]]


#: (inputs set before the step, t - the clock, h, status, the route it takes);
#: flown in this order, each from where the previous left the instance
CASES = [
    ("the first step", {}, 0.0, H, OK, ADVANCED),
    ("a good step", {"band": 0.25}, 0.0, H, OK, ADVANCED),
    ("pos on its open bound", {"pos": 0.0}, 0.0, H, DISCARD, REJECTED),
    ("pos just above it", {"pos": 5e-324}, 0.0, H, OK, ADVANCED),
    ("pos -0.0", {"pos": -0.0}, 0.0, H, DISCARD, REJECTED),
    ("band NaN", {"pos": 1.0, "band": math.nan}, 0.0, H, DISCARD, REJECTED),
    ("band on its closed bound", {"band": 1.0}, 0.0, H, OK, ADVANCED),
    ("band just above it", {"band": 1.0000000000000002}, 0.0, H, DISCARD, REJECTED),
    ("band on its lower bound", {"band": -1.0}, 0.0, H, OK, ADVANCED),
    ("open_band on its int bound 2", {"open_band": 2.0}, 0.0, H, DISCARD, REJECTED),
    ("open_band just below", {"open_band": 1.9999999999999998}, 0.0, H, OK, ADVANCED),
    ("cap +inf", {"cap": math.inf}, 0.0, H, DISCARD, REJECTED),
    ("cap on its bound, two bad inputs",
     {"cap": 3.0, "free": -math.inf, "pos": -1.0}, 0.0, H, DISCARD, REJECTED),
    ("finite inputs whose sum overflows", {"free": 1e308, "free2": 1e308, "pos": 1.0},
     0.0, H, OK, ADVANCED),
    ("a time that does not continue the clock", {}, 1e-3, H, DISCARD, REJECTED),
    ("the clock again", {}, 0.0, H, OK, ADVANCED),
    ("a time within the tolerance", {}, 1e-12, H, OK, ADVANCED),
    ("h = 0", {}, 0.0, 0.0, DISCARD, REJECTED),
    ("h NaN", {}, 0.0, math.nan, DISCARD, REJECTED),
    ("h above max_step_size", {}, 0.0, 0.5000000000000001, DISCARD, REJECTED),
    ("h = max_step_size", {}, 0.0, 0.5, OK, ADVANCED),
    ("a NaN output", {"fault": 1.0}, 0.0, H, DISCARD, ADVANCED),
    ("good again", {"fault": 0.0}, 0.0, H, OK, ADVANCED),
    ("a ValueError of the model", {"fault": 2.0}, 0.0, H, DISCARD, ADVANCED),
    ("good again", {"fault": 0.0}, 0.0, H, OK, ADVANCED),
    ("another exception of the model", {"fault": 3.0}, 0.0, H, DISCARD, ADVANCED),
    ("good again", {"fault": 0.0}, 0.0, H, OK, ADVANCED),
    ("an output missing", {"fault": 4.0}, 0.0, H, DISCARD, ADVANCED),
    ("good again", {"fault": 0.0}, 0.0, H, OK, ADVANCED),
    ("an output that is not a number", {"fault": 5.0}, 0.0, H, DISCARD, ADVANCED),
    ("good again", {"fault": 0.0}, 0.0, H, OK, ADVANCED),
    ("a SystemExit of the model", {"fault": 6.0}, 0.0, H, ERROR, ADVANCED),
    ("the undo carried out: good again", {"fault": 0.0}, 0.0, H, OK, ADVANCED),
    ("and on", {}, 0.0, H, OK, ADVANCED),
]


def test_every_check_and_failure_gives_what_the_python_path_gives(checked_fmu, slave_class):
    py = PythonSide(slave_class)
    fmu = FmuSide(Instance(checked_fmu, "inst"))
    clock = 0.0
    try:
        for what, inputs, dt, h, status, path in CASES:
            py.set(**inputs)
            fmu.set(**inputs)
            t = clock + dt
            want = py.step(t, h)
            with route() as calls:
                got = fmu.step(t, h)
            assert calls.names == path, what
            assert got[0] == want[0] == status, (what, got, want)
            if status == ERROR:     # the bridge's message, with a traceback of its path
                assert want[1] == [] and len(got[1]) == 1, what
                assert got[1][0][1].startswith("fmi2DoStep: internal error SystemExit: "
                                               "the counter stopped"), what
            else:
                assert got[1] == want[1], what
                assert (status == OK) == (want[1] == []), what
            assert fmu.values() == py.values(), what
            if status == OK:
                clock = t + h
    finally:
        fmu.inst.close()
    assert py.values()[1] == sum(1 for c in CASES if c[4] == OK)


def test_a_restored_state_sets_the_clock_the_checks_in_c_use(checked_fmu, slave_class):
    """After fmi2SetFMUstate the time to continue is the state's: the old clock is
    refused with its message, the state's taken, on the one route."""
    py = PythonSide(slave_class)
    fmu = FmuSide(Instance(checked_fmu, "inst"))
    try:
        for k in range(3):
            assert py.step(k * H, H)[0] == fmu.step(k * H, H)[0] == OK
        saved_py, saved_fmu = py.slave._get_fmu_state(), fmu.inst.slave.getFMUState()
        for k in range(3, 6):
            with route() as calls:
                assert fmu.step(k * H, H)[0] == OK
            assert calls.names == ADVANCED
            py.step(k * H, H)
        py.slave._set_fmu_state(saved_py)
        fmu.inst.slave.setFMUState(saved_fmu)
        for t, status, path, count in [(6 * H, DISCARD, REJECTED, 3), (3 * H, OK, ADVANCED, 4),
                                       (4 * H, OK, ADVANCED, 5)]:
            want = py.step(t, H)
            with route() as calls:
                got = fmu.step(t, H)
            assert calls.names == path
            assert got == want and got[0] == status
            assert (status == OK) == (got[1] == [])
            assert fmu.values() == py.values() == [count + 0.5, count]
        fmu.inst.slave.freeFMUState(saved_fmu)
    finally:
        fmu.inst.close()
