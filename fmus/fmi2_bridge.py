"""Python half of the project's FMI 2.0 co-simulation binary.

Every FMU the project builds carries two pieces of its own instead of the
pythonfmu C++ wrapper: a small C library (``fmus/native/fmi2_python.c``, the
FMU's ``binaries/linux64/<model>.so``) and this module, bundled as
``resources/rendezvous_fmi2_bridge.py``.  The C side exports the FMI 2.0
functions, finds and starts a Python runtime if the host has none, and owns
everything that is a C pointer (instances, FMU state handles, strings).  This
module owns everything that is Python:

* finding the slave class (a ``pythonfmu.Fmi2Slave`` subclass) in the FMU's
  script and creating it, as pythonfmu does, so FMU scripts stay pythonfmu
  slaves;
* the FMI 2.0 life cycle: :data:`ALLOWED` says in which states each FMI
  function may be called; any other call returns fmi2Error with a log line
  and changes nothing;
* turning what the slave does into an FMI status: ``do_step`` returning
  False is fmi2Discard, an exception with an ``fmi_status`` attribute (the
  FMU base's ``FmuError``) is that status with its message logged, any other
  exception is fmi2Error with the traceback logged.  A ``KeyboardInterrupt``
  is fmi2Error too, and the interrupt is raised again in the host's main
  thread so that a Python host still sees Ctrl-C;
* log messages: the slave's ``log_queue`` and the bridge's own messages go
  to one list, :attr:`Instance.pending`, that the C side drains into the
  host's FMI logger after every call.

An fmi2Error returned here means "this call failed and changed nothing": the
instance stays in its state and may go on (the FMU base validates before it
applies anything).  fmi2Fatal is reserved for the C side (no Python).

Every method the C side calls returns an ``int`` status, or, for the ones
that return a value (getters, states, bytes), the value or None on failure
(then fmi2Error, with the reason logged).
"""

from __future__ import annotations

import importlib
import inspect
import sys
import traceback

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4

# Life-cycle states of an instance (FMI 2.0, section 4.2.4, co-simulation).
INSTANTIATED = "instantiated"
INITIALIZATION = "initialization mode"
STEP = "step mode"
TERMINATED = "terminated"

_ALL = frozenset({INSTANTIATED, INITIALIZATION, STEP, TERMINATED})
_CANONICAL = {s: s for s in _ALL}

#: FMI function -> the states in which it may be called.  Deviations from the
#: standard's table, each on the permissive side: getters are also allowed in
#: the instantiated state (they return start values), and after fmi2Discard
#: from fmi2DoStep the instance stays in step mode (the FMU base keeps state
#: and outputs at their last good values, so the master may retry).
ALLOWED = {
    "fmi2SetupExperiment": frozenset({INSTANTIATED}),
    "fmi2EnterInitializationMode": frozenset({INSTANTIATED}),
    "fmi2ExitInitializationMode": frozenset({INITIALIZATION}),
    "fmi2Terminate": frozenset({INITIALIZATION, STEP}),
    "fmi2Reset": _ALL,
    "fmi2Get": _ALL,
    "fmi2Set": frozenset({INSTANTIATED, INITIALIZATION, STEP}),
    "fmi2DoStep": frozenset({STEP}),
    "fmi2GetFMUstate": _ALL,
    "fmi2SetFMUstate": _ALL,
    "fmi2SerializeFMUstate": _ALL,
    "fmi2DeSerializeFMUstate": _ALL,
}


class LogMessage:
    """One message for the host's logger (the attributes pythonfmu's LogMsg has)."""

    __slots__ = ("status", "category", "msg")

    def __init__(self, status, category, msg):
        self.status = status
        self.category = category
        self.msg = msg


_CATEGORY = {OK: "logAll", WARNING: "logStatusWarning", DISCARD: "logStatusDiscard",
             ERROR: "logStatusError", FATAL: "logStatusFatal"}


def prepare_runtime(resources, site_dirs, own_interpreter):
    """Make the FMU's resources folder importable.  In an interpreter that an FMU
    binary started (a host without Python), also add the site folders of the
    Python the FMU was built with (third-party packages such as jsbsim)."""
    if own_interpreter:
        sys._rendezvous_fmu_embedded = True
    if getattr(sys, "_rendezvous_fmu_embedded", False):
        import site

        for d in site_dirs:
            if d not in sys.path:
                site.addsitedir(d)
    if resources and resources not in sys.path:
        sys.path.insert(0, resources)


def new_instance(module_name, instance_name, resources, logging_on, visible, site_dirs,
                 own_interpreter):
    """(Instance, None), or (None, what went wrong with its traceback): the C side's
    fmi2Instantiate."""
    try:
        prepare_runtime(resources, site_dirs, own_interpreter)
        cls = find_slave_class(module_name)
        return Instance(cls, instance_name, resources, logging_on, visible), None
    except BaseException as exc:
        tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        return None, f"cannot create the slave of {module_name}.py: {type(exc).__name__}: {exc}\n{tb}"


def find_slave_class(module_name):
    """The most derived ``pythonfmu.Fmi2Slave`` subclass defined in the FMU's script."""
    from pythonfmu import Fmi2Slave

    module = importlib.import_module(module_name)
    found = [c for c in vars(module).values()
             if inspect.isclass(c) and issubclass(c, Fmi2Slave) and c is not Fmi2Slave
             and c.__module__ == module.__name__]
    if not found:
        raise LookupError(f"the FMU script {module_name}.py defines no pythonfmu.Fmi2Slave "
                          f"subclass")
    found.sort(key=lambda c: len(c.__mro__), reverse=True)
    return found[0]


class Instance:
    """One FMI 2.0 co-simulation instance: the slave object and its life cycle."""

    def __init__(self, slave_class, instance_name, resources, logging_on, visible):
        self.slave_class = slave_class
        self.instance_name = instance_name
        self.resources = resources
        self.visible = bool(visible)
        self.logging_on = bool(logging_on)
        #: messages for the host's logger, drained by the C side after every call
        self.pending = []
        self.state = INSTANTIATED
        self.time = None          # set by fmi2SetupExperiment / successful steps
        self.slave = None
        self._create()

    # ---------------------------------------------------------------- helpers
    def _create(self):
        self.slave = self.slave_class(instance_name=self.instance_name,
                                      resources=self.resources, visible=self.visible)
        # one list for the slave's messages and the bridge's: the C side drains it
        self.pending.extend(self.slave.log_queue)
        self.slave.log_queue = self.pending

    def log(self, status, msg):
        self.pending.append(LogMessage(status, _CATEGORY[status], msg))

    def _refuse(self, function):
        self.log(ERROR, f"{function} is not allowed in state '{self.state}'; call ignored")
        return ERROR

    def _failed(self, function, exc):
        """Status for an exception escaping the slave in ``function``."""
        if isinstance(exc, KeyboardInterrupt):
            self.log(ERROR, f"{function} interrupted (KeyboardInterrupt); the call failed")
            try:
                import _thread

                _thread.interrupt_main()
            except Exception:  # pragma: no cover - no main thread to tell
                pass
            return ERROR
        status = getattr(exc, "fmi_status", None)
        if isinstance(status, int) and WARNING <= status <= ERROR:
            self.log(status, f"{function}: {exc}")
            return status
        tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        self.log(ERROR, f"{function}: internal error {type(exc).__name__}: {exc}\n{tb}")
        return ERROR

    def _call(self, function, allowed_key, method, *args):
        if self.state not in ALLOWED[allowed_key]:
            return self._refuse(function)
        try:
            method(*args)
        except BaseException as exc:
            return self._failed(function, exc)
        return OK

    # ----------------------------------------------------------- life cycle
    def set_debug_logging(self, on):
        self.logging_on = bool(on)
        return OK

    def setup_experiment(self, tolerance, start, stop):
        status = self._call("fmi2SetupExperiment", "fmi2SetupExperiment",
                            self.slave.setup_experiment, start, stop, tolerance)
        if status == OK:
            self.time = start
        return status

    def enter_initialization_mode(self):
        status = self._call("fmi2EnterInitializationMode", "fmi2EnterInitializationMode",
                            self.slave.enter_initialization_mode)
        if status == OK:
            self.state = INITIALIZATION
        return status

    def exit_initialization_mode(self):
        status = self._call("fmi2ExitInitializationMode", "fmi2ExitInitializationMode",
                            self.slave.exit_initialization_mode)
        if status == OK:
            self.state = STEP
        return status

    def terminate(self):
        status = self._call("fmi2Terminate", "fmi2Terminate", self.slave.terminate)
        if status == OK:
            self.state = TERMINATED
        return status

    def reset(self):
        try:
            self._create()
        except BaseException as exc:
            return self._failed("fmi2Reset", exc)
        self.state = INSTANTIATED
        self.time = None
        return OK

    def do_step(self, t, h):
        if self.state != STEP:
            return self._refuse("fmi2DoStep")
        try:
            ok = self.slave.do_step(t, h)
        except BaseException as exc:
            return self._failed("fmi2DoStep", exc)
        if not ok:
            return DISCARD
        self.time = t + h
        return OK

    # ------------------------------------------------------------ variables
    def _get(self, function, method, vrs):
        try:
            return method(vrs)
        except BaseException as exc:
            self._failed(function, exc)
            return None

    def get_real(self, vrs):
        try:
            return self.slave.get_real(vrs)
        except BaseException as exc:
            self._failed("fmi2GetReal", exc)
            return None

    def get_integer(self, vrs):
        return self._get("fmi2GetInteger", self.slave.get_integer, vrs)

    def get_boolean(self, vrs):
        return self._get("fmi2GetBoolean", self.slave.get_boolean, vrs)

    def get_string(self, vrs):
        return self._get("fmi2GetString", self.slave.get_string, vrs)

    def _set(self, function, method, vrs, values):
        if self.state not in ALLOWED["fmi2Set"]:
            return self._refuse(function)
        try:
            method(vrs, values)
        except BaseException as exc:
            return self._failed(function, exc)
        return OK

    def set_real(self, vrs, values):
        if self.state == TERMINATED:
            return self._refuse("fmi2SetReal")
        try:
            self.slave.set_real(vrs, values)
        except BaseException as exc:
            return self._failed("fmi2SetReal", exc)
        return OK

    def set_integer(self, vrs, values):
        return self._set("fmi2SetInteger", self.slave.set_integer, vrs, values)

    def set_boolean(self, vrs, values):
        return self._set("fmi2SetBoolean", self.slave.set_boolean, vrs, values)

    def set_string(self, vrs, values):
        return self._set("fmi2SetString", self.slave.set_string, vrs, values)

    # ------------------------------------------------------------ FMU state
    def get_state(self):
        """(life-cycle state, time, slave state): what fmi2GetFMUstate saves."""
        try:
            return (self.state, self.time, self.slave._get_fmu_state())
        except BaseException as exc:
            self._failed("fmi2GetFMUstate", exc)
            return None

    def set_state(self, saved):
        try:
            state, time, slave_state = saved
            if state not in _ALL:
                raise ValueError(f"unknown life-cycle state {state!r}")
        except BaseException:
            self.log(ERROR, "fmi2SetFMUstate: not a state of this FMU; state unchanged")
            return ERROR
        try:
            self.slave._set_fmu_state(slave_state)
        except BaseException as exc:
            return self._failed("fmi2SetFMUstate", exc)
        self.state = state
        self.time = time
        return OK

    def serialize(self, saved):
        try:
            state, time, slave_state = saved
            body = self.slave._fmu_state_to_bytes(slave_state)
            head = f"{state}\n{'' if time is None else repr(float(time))}\n".encode("utf-8")
            return head + bytes(body)
        except BaseException as exc:
            self._failed("fmi2SerializeFMUstate", exc)
            return None

    def deserialize(self, data):
        try:
            state, time, body = bytes(data).split(b"\n", 2)
            state = _CANONICAL[state.decode("utf-8")]
            time = float(time) if time else None
        except Exception:
            self.log(ERROR, "fmi2DeSerializeFMUstate: the bytes are not a serialized state "
                            "of this FMU")
            return None
        try:
            return (state, time, self.slave._fmu_state_from_bytes(body))
        except BaseException as exc:
            self._failed("fmi2DeSerializeFMUstate", exc)
            return None
