"""The FMI 2.0 binary's doStep checks in C (docs/fmu-binary.md, "The values in C"):
once an instance has stepped, the binary checks the time, the step size and every
input itself and, when all pass, calls the FMU base's step directly
(``step_checked`` -> ``advance_checked``); when one fails it takes the bridge's
``do_step_buffered`` and the base's ``do_step``, which write the message.  What the
host sees must be what the Python path gives, check by check: the status, the
messages and the values.

CheckedStep.fmu (tests/checked_step_fmu.py) has inputs with every kind of bound, a
maximum step size and a model that fails on demand.  Each case below is flown through
the FMU (fmpy, in this process, the profile hook naming the bridge's entry of each
step) and through the slave class itself, in Python, without the binary."""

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
FAST, SLOW = "step_checked", "do_step_buffered"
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


def bridge_entries():
    """The bridge function that each doStep inside the block entered first
    (``with bridge_entries() as calls``: ``calls.names``)."""
    return PythonCalls(("rendezvous_fmi_bridge.py",), names=(FAST, SLOW))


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


#: (inputs set before the step, t - the clock, h, status, entry the binary takes);
#: flown in this order, each from where the previous left the instance
CASES = [
    ("the first step", {}, 0.0, H, OK, SLOW),
    ("a good step", {"band": 0.25}, 0.0, H, OK, FAST),
    ("pos on its open bound", {"pos": 0.0}, 0.0, H, DISCARD, SLOW),
    ("pos just above it", {"pos": 5e-324}, 0.0, H, OK, FAST),
    ("pos -0.0", {"pos": -0.0}, 0.0, H, DISCARD, SLOW),
    ("band NaN", {"pos": 1.0, "band": math.nan}, 0.0, H, DISCARD, SLOW),
    ("band on its closed bound", {"band": 1.0}, 0.0, H, OK, FAST),
    ("band just above it", {"band": 1.0000000000000002}, 0.0, H, DISCARD, SLOW),
    ("band on its lower bound", {"band": -1.0}, 0.0, H, OK, FAST),
    ("open_band on its int bound 2", {"open_band": 2.0}, 0.0, H, DISCARD, SLOW),
    ("open_band just below", {"open_band": 1.9999999999999998}, 0.0, H, OK, FAST),
    ("cap +inf", {"cap": math.inf}, 0.0, H, DISCARD, SLOW),
    ("cap on its bound, two bad inputs",
     {"cap": 3.0, "free": -math.inf, "pos": -1.0}, 0.0, H, DISCARD, SLOW),
    ("finite inputs whose sum overflows", {"free": 1e308, "free2": 1e308, "pos": 1.0},
     0.0, H, OK, FAST),
    ("a time that does not continue the clock", {}, 1e-3, H, DISCARD, SLOW),
    ("the clock again", {}, 0.0, H, OK, FAST),
    ("a time within the tolerance", {}, 1e-12, H, OK, FAST),
    ("h = 0", {}, 0.0, 0.0, DISCARD, SLOW),
    ("h NaN", {}, 0.0, math.nan, DISCARD, SLOW),
    ("h above max_step_size", {}, 0.0, 0.5000000000000001, DISCARD, SLOW),
    ("h = max_step_size", {}, 0.0, 0.5, OK, FAST),
    ("a NaN output", {"fault": 1.0}, 0.0, H, DISCARD, FAST),
    ("after a discard in C: Python's path once", {"fault": 0.0}, 0.0, H, OK, SLOW),
    ("a ValueError of the model", {"fault": 2.0}, 0.0, H, DISCARD, FAST),
    ("good again", {"fault": 0.0}, 0.0, H, OK, SLOW),
    ("another exception of the model", {"fault": 3.0}, 0.0, H, DISCARD, FAST),
    ("good again", {"fault": 0.0}, 0.0, H, OK, SLOW),
    ("an output missing", {"fault": 4.0}, 0.0, H, DISCARD, FAST),
    ("good again", {"fault": 0.0}, 0.0, H, OK, SLOW),
    ("an output that is not a number", {"fault": 5.0}, 0.0, H, DISCARD, FAST),
    ("good again", {"fault": 0.0}, 0.0, H, OK, SLOW),
    ("a SystemExit of the model", {"fault": 6.0}, 0.0, H, ERROR, FAST),
    ("the undo carried out: good again", {"fault": 0.0}, 0.0, H, OK, SLOW),
    ("and on in C", {}, 0.0, H, OK, FAST),
]


def test_every_check_and_failure_gives_what_the_python_path_gives(checked_fmu, slave_class):
    py = PythonSide(slave_class)
    fmu = FmuSide(Instance(checked_fmu, "inst"))
    clock = 0.0
    try:
        for what, inputs, dt, h, status, entry in CASES:
            py.set(**inputs)
            fmu.set(**inputs)
            t = clock + dt
            want = py.step(t, h)
            with bridge_entries() as calls:
                got = fmu.step(t, h)
            assert calls.names == [entry], what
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
    refused (in Python, with its message), the state's taken, in C."""
    py = PythonSide(slave_class)
    fmu = FmuSide(Instance(checked_fmu, "inst"))
    try:
        for k in range(3):
            assert py.step(k * H, H)[0] == fmu.step(k * H, H)[0] == OK
        saved_py, saved_fmu = py.slave._get_fmu_state(), fmu.inst.slave.getFMUState()
        for k in range(3, 6):
            with bridge_entries() as calls:
                assert fmu.step(k * H, H)[0] == OK
            assert calls.names == [FAST]
            py.step(k * H, H)
        py.slave._set_fmu_state(saved_py)
        fmu.inst.slave.setFMUState(saved_fmu)
        # the first doStep after the restore goes through Python (the values changed),
        # which tells the binary the state's clock
        for t, status, entry, count in [(6 * H, DISCARD, SLOW, 3), (3 * H, OK, FAST, 4),
                                        (4 * H, OK, FAST, 5)]:
            want = py.step(t, H)
            with bridge_entries() as calls:
                got = fmu.step(t, H)
            assert calls.names == [entry]
            assert got == want and got[0] == status
            assert (status == OK) == (got[1] == [])
            assert fmu.values() == py.values() == [count + 0.5, count]
        fmu.inst.slave.freeFMUState(saved_fmu)
    finally:
        fmu.inst.close()
