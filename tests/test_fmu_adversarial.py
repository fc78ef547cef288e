"""Adversarial FMI call sequences on every FMU, in both FMI versions: lifecycle misuse,
state handles, garbage states, identity, time, limits and many instances.

Every sequence is a *check*: a function below, run in a child process (this file run as
``python test_fmu_adversarial.py --child``), that makes raw FMI calls through fmpy's
low-level ``FMU2Slave.fmi2*`` functions, or ``FMU3Slave.fmi3*`` for an FMU's FMI 3.0
build (:class:`Inst3`; their status codes, never fmpy's exceptions) and ctypes (state
handles by reference, serialized buffers).  A check is written once, in FMI 2.0's
terms; :class:`Inst3` makes the same calls in FMI 3.0's.  The checks of one class
and one FMU share a process; a crash (negative exit code, abort, segfault, a hang)
fails the check that was running, with the stderr tail and its last FMI calls, and the
checks after it run in a new process (``fmu_support.run_check_batch``).  Each batch's
process must also exit cleanly (exit code 0, no heap-damage message): the child ends
normally, so the interpreter's and the FMU binaries' exit handlers run.

What a check expects, from the issue and the session contract:

* a call not allowed in the instance's current state returns fmi2Error (3);
* a rejected input, step or state returns fmi2Discard or fmi2Error ("rejected"), never
  fmi2OK, fmi2Warning or fmi2Fatal, and leaves the instance as it was: its outputs are
  bit-identical and the next valid doStep works and continues the reference run exactly;
* fmi2Reset brings back an instance that repeats the reference run bit for bit.

The reference run of an FMU is its scenario below (parameters and constant inputs set in
initialization mode) stepped ``N_REF`` times with ``doStep(k * H, H)``.
"""

from __future__ import annotations

import faulthandler
import hashlib
import json
import math
import random
import sys
import time
import traceback
from ctypes import Array, byref, c_char, c_double, c_int, c_size_t, c_ubyte, c_uint, c_void_p
from pathlib import Path

H = 0.0125
N_REF = 8
OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
STATUS_NAMES = {0: "OK", 1: "WARNING", 2: "DISCARD", 3: "ERROR", 4: "FATAL", 5: "PENDING"}
IS_OK = (OK, WARNING)
IS_ERROR = (ERROR,)
IS_REJECTED = (DISCARD, ERROR)
FMU_NAMES = ("PointMassAircraft", "WindField", "FlightPlan", "RendezvousGuidance",
             "JSBSimAircraft", "Datalink")
#: What the FMI 3.0 build of an FMU adds to its name (fmus.build.FMI3_SUFFIX).
FMI3_SUFFIX = "Fmi3"


def base_name(fmu):
    """The FMU (its FMI 2.0 name) whose build ``fmu`` is."""
    return fmu[:-len(FMI3_SUFFIX)] if fmu.endswith(FMI3_SUFFIX) else fmu


def fmi_version(fmu):
    return 3 if fmu.endswith(FMI3_SUFFIX) else 2

#: Parameters and (constant) inputs of every FMU's reference run.
SCENARIOS = {
    "PointMassAircraft": {
        "params": {"initial_north": 1000.0, "initial_east": -2000.0, "initial_heading": 0.5,
                   "initial_airspeed": 210.0},
        "inputs": {"heading_rate_cmd": 0.01, "acceleration_cmd": 0.2, "wind_north": 3.0,
                   "wind_east": -2.0}},
    "WindField": {
        "params": {"n_points": 3, "east_bp_1": -1000.0, "east_bp_2": 0.0, "east_bp_3": 1000.0,
                   "wind_north_bp_1": -10.0, "wind_north_bp_2": 10.0, "wind_north_bp_3": -10.0,
                   "wind_east_bp_1": 1.0, "wind_east_bp_2": 2.0, "wind_east_bp_3": 3.0,
                   "uniform_north": 0.5},
        "inputs": {"north": 10.0, "east": -250.0}},
    "FlightPlan": {   # short segments: the commands change from step to step
        "params": {"n_segments": 3,
                   "seg_1_start": 0.0, "seg_1_duration": 0.02, "seg_1_turn_rate": 0.01,
                   "seg_2_start": 0.03, "seg_2_duration": 0.02, "seg_2_turn_rate": -0.02,
                   "seg_2_accel": 0.3,
                   "seg_3_start": 0.06, "seg_3_duration": 0.05, "seg_3_turn_rate": 0.03,
                   "seg_3_accel": -0.1},
        "inputs": {}},
    "RendezvousGuidance": {   # the Fig. 2 start, in metres
        "params": {},
        "inputs": {"receiver_north": 4572.0, "receiver_east": -24384.0,
                   "receiver_v_north": 0.0, "receiver_v_east": 228.6,
                   "receiver_heading": math.pi / 2, "receiver_airspeed": 228.6,
                   "tanker_north": 0.0, "tanker_east": 0.0, "tanker_v_north": 204.216,
                   "tanker_v_east": 0.0, "tanker_heading": 0.0, "tanker_airspeed": 204.216,
                   "tanker_turn_rate": 0.0}},
    "Datalink": {   # a message every step, late and jittered, some lost, noisy
        "params": {"rate": 80.0, "latency": 0.0125, "jitter": 0.02, "loss": 0.2,
                   "outage_mean": 0.05, "correlation_time": 0.1, "seed": 7},
        "inputs": {"true_north": 100.0, "true_east": -50.0, "true_v_north": 200.0,
                   "true_v_east": 5.0, "true_heading": 0.1, "true_airspeed": 201.0,
                   "true_turn_rate": 0.01}},
    "JSBSimAircraft": {
        "params": {"aircraft": 1, "initial_north": 1000.0, "initial_east": -2000.0,
                   "initial_heading": 0.5},
        "inputs": {"heading_rate_cmd": 0.02, "acceleration_cmd": 0.3, "wind_north": 5.0,
                   "wind_east": -3.0}},
}


# ============================================================ child side: the checks
class CheckFailed(Exception):
    """A precondition of a check failed (its setup, not the behaviour under test)."""


class Check:
    def __init__(self, func, cls, fmus, timeout, versions):
        self.func, self.cls, self.fmus, self.timeout = func, cls, fmus, timeout
        self.versions = versions
        self.name = func.__name__

    def applies(self, fmu):
        return (self.fmus is None or base_name(fmu) in self.fmus) \
            and fmi_version(fmu) in self.versions


#: class -> {check name: Check}
CHECKS: dict = {}


def check(cls, fmus=None, timeout=10.0, versions=(2, 3)):
    def register(func):
        CHECKS.setdefault(cls, {})[func.__name__] = Check(func, cls, fmus, timeout, versions)
        return func
    return register


def _fmt(v):
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, c_void_p):
        return hex(v.value or 0)
    if isinstance(v, Array):
        if v._type_ is c_char:
            return f"<{len(v)} bytes>"
        return repr(list(v)) if len(v) <= 3 else f"[{len(v)} values]"
    if hasattr(v, "_obj"):     # byref(...)
        return "&" + _fmt(v._obj)
    return repr(v)


class Inst:
    """One FMU instance driven by raw FMI calls; every call's status is returned."""

    #: what the version's FMI function names begin with
    PREFIX = "fmi2"

    def __init__(self, ctx, fmu, name, guid=None):
        self.ctx, self.fmu, self.name = ctx, fmu, name
        info = ctx.fmus[fmu]
        self.vars = info["vars"]          # name -> [vr, type, causality]
        self.slave = self.load(info)
        self.freed = False
        self.component = self.instantiate(info["guid"] if guid is None else guid)
        self.slave.component = self.component
        ctx.instances.append(self)

    def load(self, info):
        from fmpy.fmi2 import FMU2Slave

        return FMU2Slave(guid=info["guid"], unzipDirectory=info["dir"],
                         modelIdentifier=info["model_identifier"], instanceName=self.name)

    def instantiate(self, guid):
        from fmpy.fmi2 import fmi2CoSimulation, fmi2False, fmi2True

        uri = Path(self.ctx.fmus[self.fmu]["dir"], "resources").as_uri()
        self.ctx.trace(f"{self.name}: fmi2Instantiate(guid={guid!r})")
        return self.slave.fmi2Instantiate(self.name.encode(), fmi2CoSimulation, guid.encode(),
                                          uri.encode(), byref(self.ctx.callbacks), fmi2False,
                                          fmi2True)

    def call(self, fname, *args):
        from fmpy.fmi1 import FMICallException

        self.ctx.trace(f"{self.name}: {fname}({', '.join(_fmt(a) for a in args)})")
        try:
            status = getattr(self.slave, fname)(self.component, *args)
        except FMICallException as exc:
            status = exc.status
        self.ctx.calls.append(f"{self.name}: {fname}({', '.join(_fmt(a) for a in args)}) -> "
                              f"{STATUS_NAMES.get(status, status)}")
        return status

    # life cycle
    def setup(self, start=0.0):
        return self.call("fmi2SetupExperiment", 0, 0.0, start, 0, 0.0)

    def enter(self):
        return self.call("fmi2EnterInitializationMode")

    def exit_init(self):
        return self.call("fmi2ExitInitializationMode")

    def step(self, t, h=H):
        return self.call("fmi2DoStep", t, h, 1)

    def terminate(self):
        return self.call(f"{self.PREFIX}Terminate")

    def reset(self):
        return self.call(f"{self.PREFIX}Reset")

    def free(self):
        if not self.freed:
            self.freed = True
            self.ctx.trace(f"{self.name}: {self.PREFIX}FreeInstance()")
            getattr(self.slave, f"{self.PREFIX}FreeInstance")(self.component)
            self.slave.freeLibrary()

    def init(self, params=None, inputs=None):
        """setupExperiment, enterInitializationMode, the scenario's parameters and inputs
        (updated by ``params``/``inputs``), exitInitializationMode: the statuses."""
        sc = SCENARIOS[base_name(self.fmu)]
        statuses = [self.setup(), self.enter(),
                    self.set(dict(sc["params"], **(params or {}))),
                    self.set(dict(sc["inputs"], **(inputs or {}))), self.exit_init()]
        return statuses

    # values
    #: the getters' and setters' type names of the version, by FMI 2.0's (a check names
    #: a variable's type in FMI 2.0's terms)
    TYPE_FUNCTION = {"Real": "Real", "Integer": "Integer"}
    #: whether the getters and setters also take the number of values (FMI 3.0)
    N_VALUES = False

    def values_call(self, direction, kind, vrs, vals):
        """The version's ``Set`` or ``Get`` (``direction``) function of the type ``kind``
        for the value references ``vrs`` and the buffer ``vals``: the status."""
        n = len(vrs)
        return self.call(f"{self.PREFIX}{direction}{self.TYPE_FUNCTION[kind]}",
                         (c_uint * n)(*vrs), n, vals, *((n,) if self.N_VALUES else ()))

    def set(self, values):
        worst = OK
        reals = [(self.vars[n][0], float(v)) for n, v in values.items() if self.vars[n][1] == "Real"]
        ints = [(self.vars[n][0], int(v)) for n, v in values.items() if self.vars[n][1] != "Real"]
        for kind, pairs, ctype in (("Real", reals, c_double), ("Integer", ints, c_int)):
            if pairs:
                vals = (ctype * len(pairs))(*[p[1] for p in pairs])
                worst = max(worst, self.values_call("Set", kind, [p[0] for p in pairs], vals))
        return worst

    def _get(self, kind, vrs, what):
        vals = ((c_double if kind == "Real" else c_int) * len(vrs))()
        status = self.values_call("Get", kind, vrs, vals)
        if status not in IS_OK:
            raise CheckFailed(f"{self.PREFIX}Get{self.TYPE_FUNCTION[kind]} of {what} returned "
                              f"{STATUS_NAMES.get(status)}")
        return list(vals)

    def get(self, names):
        return [self._get("Real" if self.vars[n][1] == "Real" else "Integer", [self.vars[n][0]],
                          n)[0] for n in names]

    def outputs(self):
        """All Real outputs, then all Integer outputs (one getter call per type)."""
        out = []
        for kind in ("Real", "Integer"):
            vrs = [vr for vr, k, causality in self.vars.values() if causality == "output" and k == kind]
            if vrs:
                out += self._get(kind, vrs, "the outputs")
        return out

    # FMU states: the functions by their version's names, the byte type of its buffers
    STATE = {"get": "fmi2GetFMUstate", "set": "fmi2SetFMUstate", "free": "fmi2FreeFMUstate",
             "size": "fmi2SerializedFMUstateSize", "serialize": "fmi2SerializeFMUstate",
             "deserialize": "fmi2DeSerializeFMUstate"}
    BYTE = c_char

    def get_state(self):
        handle = c_void_p()
        return self.call(self.STATE["get"], byref(handle)), handle

    def set_state(self, handle):
        return self.call(self.STATE["set"], handle)

    def free_state(self, handle):
        return self.call(self.STATE["free"], byref(handle))

    def serialize(self, handle):
        size = c_size_t()
        status = self.call(self.STATE["size"], handle, byref(size))
        if status not in IS_OK:
            return status, b""
        buf = (self.BYTE * size.value)()
        return self.call(self.STATE["serialize"], handle, buf, size.value), bytes(buf)

    def deserialize(self, data):
        handle = c_void_p()
        buf = (self.BYTE * len(data)).from_buffer_copy(bytes(data))
        return self.call(self.STATE["deserialize"], buf, len(data), byref(handle)), handle

    def messages(self):
        return [m for inst, _, _, m in self.ctx.messages if inst == self.name]


class Inst3(Inst):
    """An instance of an FMU's FMI 3.0 build, driven by the same calls in FMI 3.0's
    terms: setupExperiment's start time is passed by enterInitializationMode, the
    getters and setters are Float64 and Int32 ones, doStep has its output arguments."""

    #: FMI 2.0 functions called by name in a check -> the FMI 3.0 function with the
    #: same arguments
    SAME_ARGUMENTS = {"fmi2SerializedFMUstateSize": "fmi3SerializedFMUStateSize"}
    PREFIX = "fmi3"
    TYPE_FUNCTION = {"Real": "Float64", "Integer": "Int32"}
    N_VALUES = True
    STATE = {"get": "fmi3GetFMUState", "set": "fmi3SetFMUState", "free": "fmi3FreeFMUState",
             "size": "fmi3SerializedFMUStateSize", "serialize": "fmi3SerializeFMUState",
             "deserialize": "fmi3DeserializeFMUState"}
    BYTE = c_ubyte

    def __init__(self, ctx, fmu, name, guid=None):
        self.start = 0.0
        super().__init__(ctx, fmu, name, guid)

    def load(self, info):
        from fmpy.fmi3 import FMU3Slave

        return FMU3Slave(guid=info["guid"], unzipDirectory=info["dir"],
                         modelIdentifier=info["model_identifier"], instanceName=self.name)

    def instantiate(self, guid):
        from fmpy.fmi3 import fmi3IntermediateUpdateCallback

        info = self.ctx.fmus[self.fmu]
        resources = str(Path(info["dir"], "resources")) + "/"
        self.ctx.trace(f"{self.name}: fmi3InstantiateCoSimulation(token={guid!r})")
        return self.slave.fmi3InstantiateCoSimulation(
            self.name.encode(), guid.encode(), resources.encode(), False, True, False, False,
            None, 0, self.ctx.environment(self.name), self.ctx.callback3,
            fmi3IntermediateUpdateCallback())      # NULL: not used

    def call(self, fname, *args):
        return super().call(self.SAME_ARGUMENTS.get(fname, fname), *args)

    def setup(self, start=0.0):      # FMI 3.0 has no setupExperiment: kept for enter
        self.start = start
        return OK

    def enter(self):
        return self.call("fmi3EnterInitializationMode", False, 0.0, self.start, False, 0.0)

    def exit_init(self):
        return self.call("fmi3ExitInitializationMode")

    def step(self, t, h=H):
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64

        flags = [fmi3Boolean() for _ in range(3)]
        return self.call("fmi3DoStep", t, h, True, *(byref(f) for f in flags),
                         byref(fmi3Float64()))


class Ctx:
    """The child's view of one batch: the FMUs, the FMU under test, the logger, the
    reference run, and the current check's failures and FMI call trace."""

    def __init__(self, spec):
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

        self.fmus, self.fmu = spec["fmus"], spec["fmu"]
        names = list(self.fmus)
        self.other = names[(names.index(self.fmu) + 1) % len(names)]
        self.messages = []

        def logger(env, instance, status, category, message):
            self.messages.append(((instance or b"").decode("utf-8", "replace"), status,
                                  (category or b"").decode("utf-8", "replace"),
                                  (message or b"").decode("utf-8", "replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks = cb        # alive until the process exits
        # FMI 3.0's logger is told the instance by its environment: an index of names
        from fmpy.fmi3 import fmi3LogMessageCallback

        self._environments = []

        def logger3(env, status, category, message):
            name = self._environments[env - 1] if env else ""
            self.messages.append((name, status, (category or b"").decode("utf-8", "replace"),
                                  (message or b"").decode("utf-8", "replace")))

        self.callback3 = fmi3LogMessageCallback(logger3)
        self.instances = []
        self._reference = None
        self._serial = 0
        self.begin()

    def begin(self):
        self.failures, self.calls, self.notes = [], [], {}

    def trace(self, text):
        print("@@call", text, flush=True)

    # expectations (recorded; a check goes on after a failed one)
    def fail(self, message):
        self.failures.append(message)

    def expect_status(self, got, allowed, what):
        if got not in allowed:
            want = " or ".join(STATUS_NAMES[s] for s in allowed)
            self.fail(f"{what}: returned {STATUS_NAMES.get(got, got)}, expected {want}")
        return got in allowed

    def expect_equal(self, got, want, what):
        if got != want:
            diff = [(i, g, w) for i, (g, w) in enumerate(zip(got, want)) if g != w][:4]
            self.fail(f"{what}: outputs differ from the expected values (index, got, "
                      f"expected: {diff})")
        return got == want

    def environment(self, name):
        """FMI 3.0's instanceEnvironment for the instance ``name``."""
        self._environments.append(name)
        return c_void_p(len(self._environments))

    # instances
    def new(self, fmu=None, guid=None):
        self._serial += 1
        fmu = fmu or self.fmu
        return (Inst3 if fmi_version(fmu) == 3 else Inst)(self, fmu, f"i{self._serial}", guid)

    def ready(self, steps=0, fmu=None):
        """A new instance, initialized with the scenario and stepped ``steps`` times."""
        inst = self.new(fmu)
        if inst.component is None:
            raise CheckFailed(f"setup: fmi2Instantiate of {inst.fmu} with its own GUID failed: "
                              f"{inst.messages()}")
        statuses = inst.init()
        if any(s not in IS_OK for s in statuses):
            raise CheckFailed(f"setup: initialization returned {statuses}: {inst.messages()}")
        for k in range(steps):
            status = inst.step(k * H)
            if status not in IS_OK:
                raise CheckFailed(f"setup: doStep({k * H!r}) returned {STATUS_NAMES[status]}: "
                                  f"{inst.messages()[-3:]}")
        return inst

    def reference(self):
        """Outputs after initialization and after each of the N_REF steps of the
        reference run (computed once per process, in its own instance)."""
        if self._reference is None:
            inst = self.ready()
            rows = [inst.outputs()]
            for k in range(N_REF):
                if inst.step(k * H) not in IS_OK:
                    raise CheckFailed(f"setup: reference run step {k} failed: {inst.messages()[-3:]}")
                rows.append(inst.outputs())
            inst.terminate()
            inst.free()
            self._reference = rows
        return self._reference

    def expect_continues(self, inst, k, what, steps=2):
        """inst is at step k of the reference run: the next ``steps`` doSteps work and
        give the reference outputs."""
        ref = self.reference()
        for j in range(k, min(k + steps, N_REF)):
            if not self.expect_status(inst.step(j * H), IS_OK, f"{what}: then doStep({j * H!r})"):
                return False
            if not self.expect_equal(inst.outputs(), ref[j + 1], f"{what}: then doStep({j * H!r})"):
                return False
        return True

    def expect_reset_runs(self, inst, what):
        """fmi2Reset, initialization and the whole reference run, bit for bit."""
        if not self.expect_status(inst.reset(), IS_OK, f"{what}: then fmi2Reset"):
            return
        statuses = inst.init()
        if any(s not in IS_OK for s in statuses):
            self.fail(f"{what}: after fmi2Reset, initialization returned {statuses}")
            return
        ref = self.reference()
        self.expect_equal(inst.outputs(), ref[0], f"{what}: after fmi2Reset, outputs after "
                                                  f"initialization")
        self.expect_continues(inst, 0, f"{what}: after fmi2Reset", steps=N_REF)


# ---------------------------------------------------------------- lifecycle misuse
def _in_initialization_mode(ctx):
    a = ctx.new()
    a.setup()
    a.enter()
    return a


def _terminated(what):
    """An instance that terminated in step mode after 2 steps; ``what``: that call."""
    def reach(ctx):
        a = ctx.ready(2)
        ctx.expect_status(a.terminate(), IS_OK, what)
        return a
    return reach


#: Calls the state of the instance does not allow: each returns fmi2Error, and fmi2Reset
#: then brings back the reference run.  A row: the check's name, how an instance gets
#: to the state, the refused call and what it is, what the reset follows, and the FMI
#: versions that have the call.
REFUSED_CALLS = (
    ("do_step_before_initialization", lambda ctx: ctx.new(), lambda a: a.step(0.0),
     "doStep right after instantiation", "doStep before initialization", (2, 3)),
    ("do_step_in_initialization_mode", _in_initialization_mode, lambda a: a.step(0.0),
     "doStep in initialization mode", "doStep in initialization mode", (2, 3)),
    ("exit_initialization_mode_twice", lambda ctx: ctx.ready(), lambda a: a.exit_init(),
     "second exitInitializationMode", "exitInitializationMode twice", (2, 3)),
    ("enter_initialization_mode_after_initialization", lambda ctx: ctx.ready(1),
     lambda a: a.enter(), "enterInitializationMode in step mode",
     "enterInitializationMode after initialization", (2, 3)),
    ("setup_experiment_after_initialization", lambda ctx: ctx.ready(1),   # FMI 2.0 only
     lambda a: a.setup(0.0), "setupExperiment in step mode",
     "setupExperiment after initialization", (2,)),
    ("terminate_before_initialization", lambda ctx: ctx.new(), lambda a: a.terminate(),
     "terminate right after instantiation", "terminate before initialization", (2, 3)),
    ("do_step_after_terminate", _terminated("terminate in step mode"),
     lambda a: a.step(2 * H), "doStep after terminate", "doStep after terminate", (2, 3)),
    ("terminate_twice", _terminated("first terminate"), lambda a: a.terminate(),
     "second terminate", "terminate twice", (2, 3)),
)


def _refused_call_check(name, reach, call, what, then, versions):
    def refused(ctx):
        a = reach(ctx)
        ctx.expect_status(call(a), IS_ERROR, what)
        ctx.expect_reset_runs(a, then)
    refused.__name__ = name
    return check("lifecycle", versions=versions)(refused)


for _row in REFUSED_CALLS:
    _refused_call_check(*_row)


@check("lifecycle")
def reset_repeats_the_run(ctx):
    ref = ctx.reference()
    a = ctx.new()
    ctx.expect_reset_runs(a, "reset right after instantiation")
    a.reset()
    a.init()
    for k in range(3):
        a.step(k * H)
    ctx.expect_reset_runs(a, "reset in step mode after 3 steps")
    ctx.expect_status(a.terminate(), IS_OK, "terminate after the full run")
    ctx.expect_reset_runs(a, "reset after terminate")
    ctx.expect_equal(a.outputs(), ref[N_REF], "outputs at the end of the third run")


# -------------------------------------------------------------------- state handles
@check("state")
def free_state_sets_the_handle_to_null(ctx):
    a = ctx.ready(2)
    status, h = a.get_state()
    ctx.expect_status(status, IS_OK, "getFMUstate")
    if h.value is None:
        ctx.fail("getFMUstate returned OK with a NULL handle")
        return
    ctx.expect_status(a.free_state(h), IS_OK, "freeFMUstate")
    if h.value is not None:
        ctx.fail(f"freeFMUstate left *FMUstate = {h.value:#x}; FMI 2.0 requires NULL")


@check("state")
def free_state_of_a_null_handle_is_ignored(ctx):
    a = ctx.ready(1)
    ctx.expect_status(a.free_state(c_void_p()), IS_OK,
                      "freeFMUstate with *FMUstate = NULL (FMI 2.0: the call is ignored)")
    ctx.expect_continues(a, 1, "freeFMUstate(NULL)")


def _freed_copy(ctx, a, what):
    """A copy of a handle to a state of ``a``, that handle freed by freeFMUstate (``what``:
    that call, which must succeed)."""
    _, h = a.get_state()
    copy = c_void_p(h.value)
    ctx.expect_status(a.free_state(h), IS_OK, what)
    return copy


@check("state")
def serialize_a_freed_handle_is_an_error(ctx):
    a = ctx.ready(2)
    copy = _freed_copy(ctx, a, "freeFMUstate")
    size = c_size_t()
    ctx.expect_status(a.call("fmi2SerializedFMUstateSize", copy, byref(size)), IS_ERROR,
                      "serializedFMUstateSize of a freed handle")


#: State handles an instance must refuse, its outputs left as they were.  A row: the
#: check's name, the handle (of an instance stepped twice), the refused call and what
#: it is, what the outputs are compared after.
REFUSED_HANDLES = (
    ("second_free_of_a_saved_copy_is_an_error",
     lambda ctx, a: _freed_copy(ctx, a, "first freeFMUstate"), lambda a, h: a.free_state(h),
     "second freeFMUstate of the same handle", "outputs after the second free"),
    ("set_state_with_a_freed_handle_is_an_error",
     lambda ctx, a: _freed_copy(ctx, a, "freeFMUstate"), lambda a, h: a.set_state(h),
     "setFMUstate with a freed handle", "outputs after setFMUstate with a freed handle"),
    ("set_state_with_a_null_handle_is_an_error", lambda ctx, a: c_void_p(),
     lambda a, h: a.set_state(h), "setFMUstate(NULL)", "outputs after setFMUstate(NULL)"),
)


def _refused_handle_check(name, handle, call, what, after):
    def refused(ctx):
        a = ctx.ready(2)
        before = a.outputs()
        ctx.expect_status(call(a, handle(ctx, a)), IS_ERROR, what)
        ctx.expect_equal(a.outputs(), before, after)
    refused.__name__ = name
    return check("state")(refused)


for _row in REFUSED_HANDLES:
    _refused_handle_check(*_row)


def _foreign_handle(ctx, owner_fmu, what):
    a = ctx.ready(2)
    b = ctx.ready(4, fmu=owner_fmu)
    before_a, before_b = a.outputs(), b.outputs()
    status, hb = b.get_state()
    ctx.expect_status(status, IS_OK, f"getFMUstate of the {what}")
    b.step(4 * H)
    ctx.expect_status(a.set_state(hb), IS_ERROR, f"setFMUstate with a handle of {what}")
    ctx.expect_equal(a.outputs(), before_a, f"outputs after setFMUstate with a handle of {what}")
    alias = c_void_p(hb.value)
    ctx.expect_status(a.free_state(alias), IS_ERROR, f"freeFMUstate with a handle of {what}")
    # the owner's handle must still be valid after both rejected calls
    ctx.expect_status(b.set_state(hb), IS_OK, "the owner's own setFMUstate afterwards")
    ctx.expect_equal(b.outputs(), before_b, "the owner's outputs after restoring its state")
    ctx.expect_status(b.free_state(hb), IS_OK, "the owner's freeFMUstate")


@check("state")
def state_of_another_instance_is_rejected(ctx):
    _foreign_handle(ctx, ctx.fmu, "another instance of the same FMU")


@check("state")
def state_of_another_fmu_is_rejected(ctx):
    _foreign_handle(ctx, ctx.other, f"an instance of another FMU ({ctx.other})")


@check("state")
def state_round_trip_is_exact(ctx):
    """Control: valid handles keep working (set, serialize, deserialize elsewhere)."""
    ref = ctx.reference()
    a = ctx.ready(3)
    status, h = a.get_state()
    ctx.expect_status(status, IS_OK, "getFMUstate")
    ctx.expect_continues(a, 3, "step on after getFMUstate", steps=3)
    ctx.expect_status(a.set_state(h), IS_OK, "setFMUstate back to step 3")
    ctx.expect_equal(a.outputs(), ref[3], "outputs after setFMUstate")
    ctx.expect_continues(a, 3, "after setFMUstate", steps=3)
    status, blob = a.serialize(h)
    ctx.expect_status(status, IS_OK, "serializeFMUstate")
    ctx.expect_status(a.free_state(h), IS_OK, "freeFMUstate")
    b = ctx.ready(1)
    status, hb = b.deserialize(blob)
    ctx.expect_status(status, IS_OK, "deSerializeFMUstate in another instance")
    ctx.expect_status(b.set_state(hb), IS_OK, "setFMUstate of the deserialized state")
    ctx.expect_continues(b, 3, "after the deserialized state", steps=3)
    ctx.expect_status(b.free_state(hb), IS_OK, "freeFMUstate of the deserialized state")


# ------------------------------------------------------------------- garbage states
GARBAGE_AT = 4   # the instance is at step 4 of the reference run when the garbage comes


def _apply_garbage(ctx, a, data, what):
    """deSerializeFMUstate(data), then, if it was accepted, setFMUstate: one of them must
    be fmi2Error; the instance must be unchanged and go on exactly."""
    before = a.outputs()
    status, h = a.deserialize(data)
    ctx.notes.setdefault("statuses", []).append(STATUS_NAMES.get(status, status))
    if status in IS_OK and h.value is not None:
        s2 = a.set_state(h)
        ctx.notes["statuses"].append(STATUS_NAMES.get(s2, s2))
        ctx.expect_status(s2, IS_ERROR, f"{what}: deSerializeFMUstate returned "
                                        f"{STATUS_NAMES[status]}; setFMUstate of the result")
    else:
        ctx.expect_status(status, IS_ERROR, f"{what}: deSerializeFMUstate")
    if h.value is not None:
        a.free_state(h)
    ctx.expect_equal(a.outputs(), before, f"{what}: outputs afterwards")
    logged = [m for m in a.messages()]
    ctx.notes["last_message"] = logged[-1][:300] if logged else None


def _garbage_check(name, make, needs_json=False, fmus=None):
    def run(ctx):
        a = ctx.ready(GARBAGE_AT)
        status, h = a.get_state()
        status2, blob = a.serialize(h)
        if status not in IS_OK or status2 not in IS_OK:
            raise CheckFailed(f"setup: getFMUstate/serializeFMUstate returned {status}/{status2}")
        a.free_state(h)
        data = make(ctx, blob)
        if isinstance(data, str):            # a reason to skip
            ctx.notes["skipped"] = data
            return
        _apply_garbage(ctx, a, data, name.replace("_", " "))
        ctx.expect_continues(a, GARBAGE_AT, name.replace("_", " "))

    run.__name__ = f"deserialize_{name}"
    check("garbage", fmus)(run)


def _random(n):
    return lambda ctx, blob: bytes(random.Random(n).getrandbits(8) for _ in range(n))


def _flip(where):
    def make(ctx, blob):
        i = where(blob)
        return blob[:i] + bytes([blob[i] ^ 0x01]) + blob[i + 1:]
    return make


def _middle_digit(blob):
    """A digit byte near the middle: flipping its low bit gives another digit, i.e. a
    well-formed state with one changed number (only an integrity check can tell)."""
    for i in list(range(len(blob) // 2, len(blob))) + list(range(len(blob) // 2)):
        if 0x30 <= blob[i] <= 0x39:
            return i
    return len(blob) // 2


_garbage_check("empty_bytes", lambda ctx, blob: b"")
_garbage_check("one_random_byte", _random(1))
_garbage_check("64_random_bytes", _random(64))
_garbage_check("4096_random_bytes", _random(4096))
_garbage_check("truncated_to_half", lambda ctx, blob: blob[:len(blob) // 2])
_garbage_check("truncated_by_one_byte", lambda ctx, blob: blob[:-1])
_garbage_check("valid_state_twice", lambda ctx, blob: blob + blob)
_garbage_check("bitflip_in_the_first_byte", _flip(lambda blob: 0))
_garbage_check("bitflip_in_the_last_byte", _flip(lambda blob: len(blob) - 1))
_garbage_check("bitflip_in_a_digit_in_the_middle", _flip(_middle_digit))


def _json_part(blob):
    """(prefix, parsed JSON, suffix) of a serialized state that is or embeds JSON."""
    try:
        return b"", json.loads(blob.decode("utf-8")), b""
    except (UnicodeDecodeError, ValueError):
        pass
    i, j = blob.find(b"{"), blob.rfind(b"}")
    if 0 <= i < j:
        try:
            return blob[:i], json.loads(blob[i:j + 1].decode("utf-8")), blob[j + 1:]
        except (UnicodeDecodeError, ValueError):
            pass
    return None


#: First word of the digest line of the FMUs' serialized states (fmus/fmi_bridge.py).
STATE_MAGIC = b"rendezvous-fmu-state "


def _dump(prefix, obj, suffix):
    """The serialized state with ``obj`` as its JSON.  A semantic corruption must
    reach the FMU's validation, not only its integrity check: the digest line the
    bridge writes (SHA-256 of what follows it) is recomputed, as a forger would."""
    data = prefix + json.dumps(obj, sort_keys=True, separators=(",", ":")).encode() + suffix
    if data.startswith(STATE_MAGIC):
        rest = data.split(b"\n", 1)[1]
        data = STATE_MAGIC + hashlib.sha256(rest).hexdigest().encode() + b"\n" + rest
    return data


def _mutate(obj, fn, key=None):
    """Copy of the JSON tree with fn(key, leaf) applied to every leaf (fn returns the
    new leaf or the sentinel _KEEP)."""
    if isinstance(obj, dict):
        return {k: _mutate(v, fn, k) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_mutate(v, fn, key) for v in obj]
    new = fn(key, obj)
    return obj if new is _KEEP else new


_KEEP = object()


def _is_float(v):
    return isinstance(v, float)


def _json_garbage(name, transform, fmus=None):
    """A semantic corruption of a well-formed serialized state: transform(ctx, obj)
    returns the corrupted JSON object, or None if the state has no such field."""
    def make(ctx, blob):
        part = _json_part(blob)
        if part is None:
            return "the serialized state is not JSON and embeds no JSON object"
        prefix, obj, suffix = part
        control = _dump(prefix, obj, suffix)
        if control != blob:   # re-serialized by us: check that it is still accepted
            a = ctx.ready(GARBAGE_AT)
            status, h = a.deserialize(control)
            ok = status in IS_OK and h.value is not None and a.set_state(h) in IS_OK
            if h.value is not None:
                a.free_state(h)
            if not ok:
                return ("the state's JSON re-serialized unchanged is rejected (an integrity "
                        "check?): semantic corruptions cannot be made through serialization")
        bad = transform(ctx, obj)
        if bad is None or bad == obj:
            return f"the serialized state has no field that {name} can corrupt"
        return _dump(prefix, bad, suffix)

    _garbage_check(f"json_{name}", make, fmus=fmus)


def _outputs_nan(ctx, obj):
    outs = {n for n, (vr, kind, c) in ctx.fmus[ctx.fmu]["vars"].items()
            if c == "output" and kind == "Real"}
    return _mutate(obj, lambda k, v: math.nan if k in outs and _is_float(v) else _KEEP)


def _all_numbers(value):
    return lambda ctx, obj: _mutate(obj, lambda k, v: value if _is_float(v) else _KEEP)


def _under(key, value):
    """Every float leaf below the (first-level or deeper) key ``key`` set to value."""
    def transform(ctx, obj):
        def walk(o, inside):
            if isinstance(o, dict):
                return {k: walk(v, inside or k == key) for k, v in o.items()}
            if isinstance(o, list):
                return [walk(v, inside) for v in o]
            return value if inside and _is_float(o) else o
        return walk(obj, False)
    return transform


def _key(key, value, only=lambda v: True):
    return lambda ctx, obj: _mutate(obj, lambda k, v: (value(ctx) if callable(value) else value)
                                    if k == key and only(v) else _KEEP)


def _first_output(ctx):
    return next(n for n, (vr, kind, c) in ctx.fmus[ctx.fmu]["vars"].items()
                if c == "output" and kind == "Real")


def _output_not_a_number(ctx, obj):
    out = _first_output(ctx)
    return _mutate(obj, lambda k, v: "abc" if k == out and _is_float(v) else _KEEP)


def _output_missing(ctx, obj):
    out = _first_output(ctx)

    def walk(o):
        if isinstance(o, dict):
            return {k: walk(v) for k, v in o.items() if not (k == out and _is_float(v))}
        if isinstance(o, list):
            return [walk(v) for v in o]
        return o
    return walk(obj)


_json_garbage("outputs_nan", _outputs_nan)
_json_garbage("all_numbers_nan", _all_numbers(math.nan))
_json_garbage("all_numbers_inf", _all_numbers(math.inf))
#: The FMUs whose state has a model part (WindField and FlightPlan are stateless).
STATEFUL = ("PointMassAircraft", "JSBSimAircraft", "RendezvousGuidance", "Datalink")
_json_garbage("model_state_nan", _under("model_state", math.nan), fmus=STATEFUL)
_json_garbage("time_nan", _key("time", math.nan, _is_float))
_json_garbage("bogus_mode", _key("mode", "bogus", lambda v: isinstance(v, str)))
_json_garbage("other_model_name", _key("model_name", lambda ctx: ctx.other,
                                       lambda v: isinstance(v, str)))
_json_garbage("output_not_a_number", _output_not_a_number)
_json_garbage("output_missing", _output_missing)
_json_garbage("not_an_object", lambda ctx, obj: [obj])


# ------------------------------------------------------------------------ identity
def _refused(ctx, guid, what):
    inst = ctx.new(guid=guid)
    if inst.component is not None:
        ctx.fail(f"fmi2Instantiate with {what} (guid {guid!r}) returned an instance, "
                 f"expected NULL")
        inst.free()
    else:
        inst.freed = True
        inst.slave.freeLibrary()
        if not any(w in m.lower() for m in inst.messages()
                   for w in ("guid", "instantiationtoken")):
            ctx.fail(f"fmi2Instantiate with {what} returned NULL but logged no message naming "
                     f"the GUID: {inst.messages()}")
    # the right GUID still works in the same process
    good = ctx.ready()
    ctx.expect_continues(good, 0, f"a correct instance after {what}", steps=N_REF)


@check("identity")
def wrong_guid_is_refused(ctx):
    _refused(ctx, "{00000000-0000-0000-0000-000000000000}", "a wrong GUID")


@check("identity")
def empty_guid_is_refused(ctx):
    _refused(ctx, "", "an empty GUID")


@check("identity")
def guid_of_another_fmu_is_refused(ctx):
    _refused(ctx, ctx.fmus[ctx.other]["guid"], f"the GUID of {ctx.other}")


# ---------------------------------------------------------------------------- time
def _time_check(name, t, h, after=1):
    def run(ctx):
        a = ctx.ready(after)            # the FMU's clock is at after * H
        before = a.outputs()
        if ctx.expect_status(a.step(t, h), IS_REJECTED,
                             f"doStep(currentCommunicationPoint={t!r}, communicationStepSize="
                             f"{h!r}) with the FMU's clock at {after * H!r} s"):
            ctx.expect_equal(a.outputs(), before, "outputs after the rejected doStep")
            ctx.expect_continues(a, after, "the rejected doStep", steps=3)

    run.__name__ = name
    check("time")(run)


_time_check("step_from_the_past", -5.0, H)
_time_check("step_from_the_future", 5.0, H)
_time_check("step_repeats_the_last_interval", 0.0, H)
_time_check("step_from_just_ahead_of_the_clock", 1.5 * H, H)
_time_check("nan_time", math.nan, H)
_time_check("inf_time", math.inf, H)
_time_check("nan_step_size", H, math.nan)
_time_check("inf_step_size", H, math.inf)
_time_check("negative_step_size", H, -H)
_time_check("zero_step_size", H, 0.0)


@check("time")
def clock_tolerates_rounding(ctx):
    """Control: communication points accumulated as t += h (not k * h) are the FMU's
    own clock up to rounding and must be accepted."""
    a = ctx.ready()
    t = 0.0
    for k in range(N_REF):
        if not ctx.expect_status(a.step(t), IS_OK, f"doStep({t!r}) (accumulated, step {k})"):
            break
        t += H
    ctx.notes["accumulated_vs_multiplied"] = [t, N_REF * H]


# -------------------------------------------------------------------------- limits
@check("limits", fmus=("JSBSimAircraft",), timeout=6.0)
def huge_step_returns_quickly(ctx):
    a = ctx.ready(1)
    t0 = time.perf_counter()
    status = a.step(H, 1e9)
    elapsed = time.perf_counter() - t0
    ctx.notes["elapsed_s"] = elapsed
    ctx.expect_status(status, IS_REJECTED, "doStep with a 1e9 s step")
    if elapsed > 2.0:
        ctx.fail(f"doStep with a 1e9 s step took {elapsed:.1f} s")
    ctx.expect_continues(a, 1, "the 1e9 s step")


def _rejected_at_init(ctx, what, params=None, inputs=None, names=()):
    a = ctx.new()
    statuses = a.init(params, inputs)
    ctx.notes["init_statuses"] = [STATUS_NAMES.get(s, s) for s in statuses]
    exit_status = statuses[-1]
    if exit_status in IS_OK:
        step_status = a.step(0.0)
        ctx.notes["step_status"] = STATUS_NAMES.get(step_status, step_status)
        if step_status in IS_OK:
            ctx.fail(f"{what}: exitInitializationMode and the first doStep both returned OK "
                     f"(outputs {dict(zip(names, a.get(list(names))))})")
        else:
            ctx.expect_status(step_status, IS_REJECTED, f"{what}: first doStep")
    else:
        ctx.expect_status(exit_status, IS_ERROR, f"{what}: exitInitializationMode")
    key = next(iter(params or inputs))
    if not any(key in m for m in a.messages()):
        ctx.fail(f"{what}: no message names {key}: {a.messages()[-3:]}")


@check("limits", fmus=("JSBSimAircraft",))
def initial_north_beyond_range_is_rejected(ctx):
    _rejected_at_init(ctx, "initial_north = 2e7 m", params={"initial_north": 2e7},
                      names=("north", "east"))


@check("limits", fmus=("JSBSimAircraft",))
def initial_east_beyond_range_is_rejected(ctx):
    _rejected_at_init(ctx, "initial_east = 4e7 m", params={"initial_east": 4e7},
                      names=("north", "east"))


def _bad_input(ctx, name, value):
    a = ctx.ready(1)
    before = a.outputs()
    set_status = a.set({name: value})
    step_status = a.step(H)
    ctx.notes["statuses"] = [STATUS_NAMES.get(set_status), STATUS_NAMES.get(step_status)]
    if set_status in IS_OK:
        rejected = ctx.expect_status(step_status, IS_REJECTED, f"doStep with {name} = {value!r} m/s")
    else:
        rejected = ctx.expect_status(set_status, IS_ERROR, f"setReal {name} = {value!r} m/s")
    if not any(name in m for m in a.messages()):
        ctx.fail(f"no message names {name}: {a.messages()[-3:]}")
    if rejected:
        ctx.expect_equal(a.outputs(), before, f"outputs after the rejected {name}")
        a.set({name: SCENARIOS[base_name(ctx.fmu)]["inputs"][name]})
        ctx.expect_continues(a, 1, f"{name} = {value!r} and back")


@check("limits", fmus=("RendezvousGuidance",))
def zero_receiver_airspeed_is_rejected(ctx):
    _bad_input(ctx, "receiver_airspeed", 0.0)


@check("limits", fmus=("RendezvousGuidance",))
def negative_tanker_airspeed_is_rejected(ctx):
    _bad_input(ctx, "tanker_airspeed", -204.216)


@check("limits", fmus=("RendezvousGuidance",))
def zero_airspeed_at_initialization_is_rejected(ctx):
    _rejected_at_init(ctx, "receiver_airspeed = 0 at initialization",
                      inputs={"receiver_airspeed": 0.0}, names=("heading_rate_cmd",))


# ------------------------------------------------------------------ many instances
@check("many", timeout=60.0)
def fifty_instances(ctx):
    """25 instances alive at once (initialized, stepped, freed in creation order), then
    25 created, run and freed one after the other."""
    alive = [ctx.ready(1) for _ in range(25)]
    for inst in alive:
        ctx.expect_status(inst.step(H), IS_OK, f"{inst.name}: doStep with 25 instances alive")
        ctx.expect_status(inst.terminate(), IS_OK, f"{inst.name}: terminate")
        inst.free()
    for _ in range(25):
        inst = ctx.ready(2)
        ctx.expect_status(inst.terminate(), IS_OK, f"{inst.name}: terminate")
        inst.free()


@check("many", timeout=60.0)
def every_fmu_interleaved(ctx):
    """10 instances of every FMU in one process, this FMU's first, interleaved."""
    order = list(ctx.fmus)
    order = order[order.index(ctx.fmu):] + order[:order.index(ctx.fmu)]
    insts = [ctx.ready(1, fmu=f) for _ in range(10) for f in order]
    for inst in insts:
        ctx.expect_status(inst.step(H), IS_OK, f"{inst.name} ({inst.fmu}): doStep")
    for inst in insts[::2] + insts[1::2]:
        inst.terminate()
        inst.free()


def child_main():
    """Run the checks named in the JSON spec on stdin (see fmu_support.run_check_batch)."""
    spec = json.load(sys.stdin)
    ctx = Ctx(spec)
    checks = {name: c for group in CHECKS.values() for name, c in group.items()}
    for name in spec["checks"]:
        c = checks[name]
        ctx.begin()
        first_instance = len(ctx.instances)
        print("@@start", name, flush=True)
        faulthandler.dump_traceback_later(c.timeout, exit=True)
        error = None
        try:
            c.func(ctx)
        except CheckFailed as exc:
            error = str(exc)
        except Exception:
            error = "the check itself raised:\n" + traceback.format_exc()
        for inst in ctx.instances[first_instance:]:
            inst.free()              # fmi2FreeInstance is allowed in every state
        faulthandler.cancel_dump_traceback_later()
        result = {"check": name, "failures": ctx.failures + ([error] if error else []),
                  "notes": ctx.notes, "calls": ctx.calls[-40:],
                  "messages": [m[3][:300] for m in ctx.messages[-8:]]}
        print("@@result", json.dumps(result), flush=True)
        del ctx.messages[:]
    print("@@survived", flush=True)


if __name__ == "__main__" and "--child" in sys.argv:
    child_main()
    sys.exit(0)


# ============================================================ pytest side
import pytest  # noqa: E402

pytest.importorskip("fmpy")
pytest.importorskip("jsbsim")

from fmu_support import HEAP_DAMAGE_MARKERS, describe_crash, run_check_batch  # noqa: E402


@pytest.fixture(scope="session")
def batches(fmus):
    """(fmu, class) -> (results, processes), each batch run once, on first use."""
    # the FMI 3.0 types by their FMI 2.0 names (a check is written in FMI 2.0's terms)
    kinds = {"Float64": "Real", "Int32": "Integer"}
    spec_fmus = {name: {"dir": f.dir, "guid": f.md.guid,
                        "model_identifier": f.md.coSimulation.modelIdentifier,
                        "vars": {v.name: [v.valueReference, kinds.get(v.type, v.type),
                                          v.causality]
                                 for v in f.md.modelVariables if v.causality != "independent"}}
                 for name, f in fmus.items() if base_name(name) in FMU_NAMES}
    cache = {}

    def get(fmu, cls):
        if (fmu, cls) not in cache:
            names = [n for n, c in CHECKS[cls].items() if c.applies(fmu)]
            same_version = {n: f for n, f in spec_fmus.items()
                            if fmi_version(n) == fmi_version(fmu)}
            cache[fmu, cls] = run_check_batch(__file__, {"fmus": same_version, "fmu": fmu},
                                              names)
        return cache[fmu, cls]
    return get


def _judge(batches, fmu, cls, name):
    results, _ = batches(fmu, cls)
    r = results[name]
    if r.get("crashed"):
        pytest.fail(describe_crash(r), pytrace=False)
    if r["notes"].get("skipped"):
        pytest.skip(r["notes"]["skipped"])
    if r["failures"]:
        calls = "\n    ".join(r["calls"][-15:])
        msgs = "\n    ".join(r["messages"])
        pytest.fail("\n".join(r["failures"]) + f"\nnotes: {r['notes']}\nlast FMI calls:\n    "
                    f"{calls}\nlast log messages:\n    {msgs}", pytrace=False)


#: What each class of checks asserts of every FMU it applies to.
CLASSES = {
    "lifecycle": "misuse of the life cycle is an error, and a reset recovers",
    "state": "FMU state handles: freed, null or foreign ones are errors; round trips exact",
    "garbage": "garbage states are rejected and change nothing",
    "identity": "an instance is refused a wrong, empty or another FMU's GUID",
    "time": "a time inconsistent with the instance's clock is rejected",
    "limits": "values beyond the declared ranges are rejected; a huge step returns quickly",
    "many": "many instances, and every FMU interleaved, in one process",
}


#: The FMI 3.0 builds checked here.  What the checks exercise of the FMI 3.0 build is
#: its binary and bridge, the same for every FMU (each FMU's own behaviour is its
#: slave's, checked above on its FMI 2.0 build, and test_fmu_fmi3.py steps every FMI
#: 3.0 build bit for bit as its FMI 2.0 twin); two FMUs keep the suite's time: the
#: guidance (Integer output, 61 variables) and the wind field (Integer parameter).
#: The "many" class interleaves every FMI 3.0 FMU all the same.
FMI3_CHECKED = ("RendezvousGuidance", "WindField")
#: Every FMU's FMI 2.0 build and the FMI 3.0 builds of FMI3_CHECKED.
ALL_FMUS = FMU_NAMES + tuple(n + FMI3_SUFFIX for n in FMI3_CHECKED)


@pytest.mark.parametrize("cls, fmu, name", [
    pytest.param(cls, fmu, name, id=f"{cls}-{fmu}-{name}")
    for cls in CLASSES for name, c in CHECKS[cls].items() for fmu in ALL_FMUS
    if c.applies(fmu)])
def test_adversarial_check(batches, cls, fmu, name):
    """One check of a class (:data:`CLASSES` says what the class asserts) on one FMU."""
    _judge(batches, fmu, cls, name)


def test_every_class_of_checks_is_run():
    assert set(CLASSES) == set(CHECKS)


@pytest.mark.parametrize("fmu, cls", [
    pytest.param(fmu, cls, id=f"{fmu}-{cls}") for cls in CHECKS for fmu in ALL_FMUS
    if any(c.applies(fmu) for c in CHECKS[cls].values())])
def test_every_process_exits_cleanly(batches, fmu, cls):
    """The processes of the batch ended normally: exit 0 after the last check (the
    exit handlers of the interpreter and the FMU binaries ran), no heap damage reported."""
    _, processes = batches(fmu, cls)
    bad = [p for p in processes if p["returncode"] != 0 or not p["survived"]
           or any(m in p["stderr"] for m in HEAP_DAMAGE_MARKERS)]
    if bad:
        pytest.fail("\n\n".join(f"process exit {p['returncode']} (survived: {p['survived']}, "
                                f"last check started: {p['after']}):\n{p['stderr'][-1500:]}"
                                for p in bad), pytrace=False)
