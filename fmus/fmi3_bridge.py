"""Python half of the project's FMI 3.0 co-simulation binary.

The FMI 3.0 counterpart of ``fmi2_bridge.py``: the C side
(``fmus/native/fmi3_python.c``, the FMU's ``binaries/x86_64-linux/<model>.so``)
exports the FMI 3.0 functions, finds or starts a Python runtime and owns every C
pointer; this module, bundled as ``resources/rendezvous_fmi3_bridge.py`` with
``resources/rendezvous_fmi_bridge_common.py`` (what both bridges share, see
``fmi_bridge_common.py``), owns everything that is Python:

* finding the slave class (a ``pythonfmu3.Fmi3Slave`` subclass) in the FMU's
  script and creating it as pythonfmu3 does (keyword arguments ``instance_name``,
  ``resources``, ``visible``), so FMU scripts stay pythonfmu3 slaves; the methods
  called are pythonfmu3's: ``setup_experiment(start)`` and
  ``enter_initialization_mode()`` at fmi3EnterInitializationMode,
  ``exit_initialization_mode``, ``do_step(t, h)`` (an ``Fmi3StepResult``, or a
  truth value), ``terminate``, ``get_float64/int32/int64/uint64/boolean/string``,
  the setters, ``_get_fmu_state``/``_set_fmu_state``/``_fmu_state_to_bytes``/
  ``_fmu_state_from_bytes``; fmi3Reset creates a new slave object;
* the FMI 3.0 co-simulation life cycle without event mode (instantiated,
  initialization mode, step mode, terminated): :data:`ALLOWED` says in which
  states each function may be called, any other call is fmi3Error with a log line
  and changes nothing;
* doStep's arguments: a currentCommunicationPoint that is not finite or does not
  continue the instance's own time (the start time, the end of the last
  successful step, or a restored state's time; rounding within
  :data:`TIME_TOLERANCE` relative, never half a step) and a step size that is not
  finite and > 0 are fmi3Error, the slave is not called;
* the setters' variables (:class:`SetterRules`): every value reference is checked
  before anything is set, against the slave's variables: a type other than the
  setter's, an output, the independent variable ``time``, a constant, or a fixed
  parameter after fmi3ExitInitializationMode is fmi3Error with a log line that names
  the variable, and nothing is set (the FMI 2.0 FMUs' base makes the same checks);
* statuses as in the FMI 2.0 bridge (``fmi_bridge_common.InstanceBase.failed``):
  a step result's status is passed through (a falsy non-result is a discard), its
  terminateSimulation as :data:`TERMINATE_FLAG` added to the status.

Every method the C side calls returns an ``int`` status, or, for the ones that
return a value (getters, states, bytes), the value or None on failure (then
fmi3Error, with the reason logged).
"""

from __future__ import annotations

import importlib.util
import math
import os


def _load_common():
    """The shared bridge module from this file's folder (bundled or source name)."""
    here = os.path.dirname(os.path.abspath(__file__))
    for name in ("rendezvous_fmi_bridge_common.py", "fmi_bridge_common.py"):
        path = os.path.join(here, name)
        if os.path.isfile(path):
            spec = importlib.util.spec_from_file_location("rendezvous_fmi_bridge_common", path)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            return module
    raise ImportError(f"rendezvous_fmi_bridge_common.py is missing next to {__file__}")


_common = _load_common()
OK, WARNING, DISCARD, ERROR, FATAL = (_common.OK, _common.WARNING, _common.DISCARD,
                                      _common.ERROR, _common.FATAL)
LogMessage = _common.LogMessage

# Life-cycle states of an instance (FMI 3.0, section 4.2, co-simulation without
# event mode: this FMU declares hasEventMode = false).
INSTANTIATED, INITIALIZATION, STEP, TERMINATED = _common.STATES
STATES = _common.STATES
_ALL = frozenset(STATES)

#: FMI function -> the states in which it may be called.  Deviations from the
#: standard, on the permissive side as in the FMI 2.0 bridge: getters also in
#: the instantiated state (start values), fmi3Terminate also in initialization
#: mode, and after fmi3Discard from fmi3DoStep the instance stays in step mode.
ALLOWED = {
    "fmi3EnterInitializationMode": frozenset({INSTANTIATED}),
    "fmi3ExitInitializationMode": frozenset({INITIALIZATION}),
    "fmi3Terminate": frozenset({INITIALIZATION, STEP}),
    "fmi3Reset": _ALL,
    "fmi3Get": _ALL,
    "fmi3Set": frozenset({INSTANTIATED, INITIALIZATION, STEP}),
    "fmi3DoStep": frozenset({STEP}),
    "fmi3GetFMUState": _ALL,
    "fmi3SetFMUState": _ALL,
    "fmi3SerializeFMUState": _ALL,
    "fmi3DeserializeFMUState": _ALL,
}

#: Relative tolerance of the check that doStep's currentCommunicationPoint
#: continues the instance's time (the FMI 2.0 base's TIME_TOLERANCE, the same
#: reasoning: a correct master's t = t0 + n*h differs from (t0 + (n-1)*h) + h by
#: rounding only, about 1e-14 relative).
TIME_TOLERANCE = 1e-9

#: Added to do_step's status when the slave asks to end the simulation
#: (terminateSimulation), so the C side learns both from one int.
TERMINATE_FLAG = 8


class SetterRules:
    """Which variables each setter may set in each life-cycle state, from the slave's
    pythonfmu3 variables (FMI 3.0 section 2.2.8, on the permissive side as the FMI 2.0
    base): parameters that are not constants before fmi3ExitInitializationMode, then
    only tunable ones; inputs in every state but terminated; outputs, locals,
    calculated and structural parameters and the independent variable never."""

    #: setter -> (the pythonfmu3 variable classes it sets, the FMI type name)
    TYPES = {"fmi3SetFloat64": (("Float64",), "Float64"),
             "fmi3SetInt32": (("Int32",), "Int32"),
             "fmi3SetInt64": (("Int64", "Enumeration"), "Int64"),
             "fmi3SetUInt64": (("UInt64",), "UInt64"),
             "fmi3SetBoolean": (("Boolean",), "Boolean"),
             "fmi3SetString": (("String",), "String")}

    def __init__(self, slave):
        from pythonfmu3 import variables as kinds

        classes = [(n, getattr(kinds, n)) for n in ("Float64", "Int32", "Int64", "UInt64",
                                                   "Boolean", "String", "Enumeration")]
        #: value reference -> (name, FMI type name, causality, variability)
        self.variables = {}
        for vr, var in slave.vars.items():
            kind = next((n for n, c in classes if isinstance(var, c)), type(var).__name__)
            causality = var.causality.name if var.causality is not None else "local"
            variability = (var.variability.name if var.variability is not None
                           else "continuous")
            self.variables[vr] = (var.name, kind, causality, variability)
        #: setter -> state -> the value references it may set then
        self.allowed = {}
        for function, (types, _) in self.TYPES.items():
            of_type = {vr: v for vr, v in self.variables.items() if v[1] in types}
            before = frozenset(vr for vr, (_, _, c, var) in of_type.items()
                               if c in ("parameter", "input") and var != "constant")
            step = frozenset(vr for vr, (_, _, c, var) in of_type.items()
                             if (c == "input" and var != "constant")
                             or (c == "parameter" and var == "tunable"))
            self.allowed[function] = {INSTANTIATED: before, INITIALIZATION: before,
                                      STEP: step, TERMINATED: frozenset()}

    def refusal(self, function, state, vrs, values):
        """Why ``function`` may not set ``vrs`` in ``state`` (the first value reference
        refused), or None if it may set them all."""
        allowed = self.allowed[function][state]
        if allowed.issuperset(vrs):
            return None
        values = list(values) if values is not None else []
        vrs = list(vrs)
        for i, vr in enumerate(vrs):
            if vr in allowed:
                continue
            shown = (f"value {values[i]!r} not set" if len(values) == len(vrs)
                     else "not set")
            info = self.variables.get(vr)
            if info is None:
                return (f"{function}: valueReference {vr!r} is not a variable of this FMU; "
                        f"nothing set")
            name, kind, causality, variability = info
            types, type_name = self.TYPES[function]
            if kind not in types:
                return (f"{function}: variable {name} (valueReference {vr}) is of type "
                        f"{kind}, not {type_name}; {shown} (nothing set)")
            if causality == "independent":
                return (f"{function}: {name} is the independent variable and cannot be set "
                        f"(it advances with fmi3DoStep); {shown} (nothing set)")
            if causality not in ("parameter", "input"):
                what = {"output": "an output", "local": "a local variable",
                        "calculatedParameter": "a calculated parameter",
                        "structuralParameter": "a structural parameter"}.get(causality,
                                                                             causality)
                return f"{function}: {name} is {what} and cannot be set; {shown} (nothing set)"
            if variability == "constant":
                return f"{function}: {name} is a constant and cannot be set; {shown} (nothing set)"
            return (f"{function}: parameter {name} is {variability} and cannot be changed "
                    f"after initialization (state '{state}'); {shown} (nothing set; use "
                    f"fmi3Reset)")
        return None     # pragma: no cover - issuperset said one is not allowed


def new_instance(module_name, instance_name, resources, logging_on, visible, site_dirs,
                 own_interpreter):
    """(Instance, None), or (None, what went wrong with its traceback): the C side's
    fmi3InstantiateCoSimulation."""
    try:
        _common.prepare_runtime(resources, site_dirs, own_interpreter)
        from pythonfmu3 import Fmi3Slave

        cls = _common.find_slave_class(module_name, Fmi3Slave, "pythonfmu3.Fmi3Slave")
        return Instance(cls, instance_name, resources, logging_on, visible), None
    except BaseException as exc:
        return None, _common.describe_failure(module_name, exc)


def _num(x):
    return repr(float(x)) if isinstance(x, (int, float)) else repr(x)


class Instance(_common.InstanceBase):
    """One FMI 3.0 co-simulation instance: the slave object and its life cycle."""

    STATES = STATES
    ALLOWED = ALLOWED
    SET_KEY = "fmi3Set"
    #: a getter's or setter's exceptions that mean an unknown valueReference or a
    #: value of the wrong type (pythonfmu3 raises KeyError and TypeError)
    UNKNOWN = (KeyError, TypeError)
    STATE_FUNCTIONS = ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3SerializeFMUState",
                       "fmi3DeserializeFMUState")

    def __init__(self, slave_class, instance_name, resources, logging_on, visible):
        super().__init__(slave_class, instance_name, resources, logging_on, visible)
        #: doStep's terminateSimulation of the last step (read by the C side)
        self.terminate_simulation = False
        self.rules = None
        self.create()

    def create(self, **kwargs):
        slave = super().create(**kwargs)
        self.rules = SetterRules(slave)
        return slave

    # ----------------------------------------------------------- life cycle
    def set_debug_logging(self, on):
        self.logging_on = bool(on)
        return OK

    def enter_initialization_mode(self, tolerance, start, stop):
        function = "fmi3EnterInitializationMode"
        if not self.allowed(function):
            return self.refuse(function)
        if not math.isfinite(start):
            self.log(ERROR, f"{function}: startTime = {_num(start)} s is not a finite number; "
                            f"call ignored")
            return ERROR
        if stop is not None and not stop >= start:
            self.log(ERROR, f"{function}: stopTime = {_num(stop)} s is not a number >= "
                            f"startTime = {_num(start)} s; call ignored")
            return ERROR
        try:
            self.slave.setup_experiment(start)
            self.slave.enter_initialization_mode()
        except BaseException as exc:
            return self.failed(function, exc)
        self.time = float(start)
        self.state = INITIALIZATION
        return OK

    def exit_initialization_mode(self):
        status = self.call("fmi3ExitInitializationMode", "fmi3ExitInitializationMode",
                           self.slave.exit_initialization_mode)
        if status == OK:
            self.state = STEP
        return status

    def terminate(self):
        status = self.call("fmi3Terminate", "fmi3Terminate", self.slave.terminate)
        if status == OK:
            self.state = TERMINATED
        return status

    def reset(self):
        try:
            self.create()
        except BaseException as exc:
            return self.failed("fmi3Reset", exc)
        self.state = INSTANTIATED
        self.time = None
        self.terminate_simulation = False
        return OK

    def do_step(self, t, h):
        if self.state != STEP:
            return self.refuse("fmi3DoStep")
        clock = self.time
        if t != clock:
            if not (math.isfinite(t) and math.isfinite(h) and h > 0.0):
                return self._bad_step(t, h)
            tol = min(TIME_TOLERANCE * max(1.0, abs(clock)), 0.5 * h)
            if not abs(t - clock) <= tol:
                self.log(ERROR, f"fmi3DoStep rejected: currentCommunicationPoint = {_num(t)} s "
                                f"does not continue this instance's time {_num(clock)} s (its "
                                f"start time, the end of its last successful step or its "
                                f"restored state's time); allowed is {_num(clock)} s within "
                                f"{tol!r} s; state, outputs and time kept")
                return ERROR
        elif not (math.isfinite(h) and h > 0.0):
            return self._bad_step(t, h)
        try:
            result = self.slave.do_step(t, h)
        except BaseException as exc:
            return self.failed("fmi3DoStep", exc)
        try:
            status = int(result.status)
            terminate = bool(result.terminateSimulation)
        except AttributeError:        # a plain truth value, as pythonfmu3 allows
            status, terminate = (OK if result else DISCARD), False
        except Exception:
            status, terminate = -1, False
        if not OK <= status <= ERROR:
            self.log(ERROR, f"fmi3DoStep: the slave returned {result!r}, not a step result; "
                            f"taken as an error")
            status = ERROR
        if status <= WARNING:
            self.time = t + h
        self.terminate_simulation = terminate
        return status + TERMINATE_FLAG if terminate else status

    def _bad_step(self, t, h):
        self.log(ERROR, f"fmi3DoStep rejected: currentCommunicationPoint = {_num(t)} s and "
                        f"communicationStepSize = {_num(h)} s must be finite and the step size "
                        f"> 0; state, outputs and time kept")
        return ERROR

    # ------------------------------------------------------------ variables
    def get_float64(self, vrs):         # hot: called every step
        try:
            return self.slave.get_float64(vrs)
        except (KeyError, TypeError) as exc:
            self.unknown("fmi3GetFloat64", exc)
            return None
        except BaseException as exc:
            self.failed("fmi3GetFloat64", exc)
            return None

    get_int32 = _common.getter("fmi3GetInt32", "get_int32")
    get_int64 = _common.getter("fmi3GetInt64", "get_int64")
    get_boolean = _common.getter("fmi3GetBoolean", "get_boolean")
    get_string = _common.getter("fmi3GetString", "get_string")

    def get_uint64(self, vrs):
        r = self.get("fmi3GetUInt64", self.slave.get_uint64, vrs)
        return None if r is None else [int(getattr(v, "value", v)) for v in r]

    def set(self, function, method, vrs, values):
        """As :meth:`InstanceBase.set`, the variables checked first (nothing set if
        one may not be set now)."""
        if self.state in self.ALLOWED[self.SET_KEY]:
            why = self.rules.refusal(function, self.state, vrs, values)
            if why is not None:
                self.log(ERROR, why)
                return ERROR
        return super().set(function, method, vrs, values)

    def set_float64(self, vrs, values):  # hot: called every step
        if self.state == TERMINATED:
            return self.refuse("fmi3SetFloat64")
        if not self.rules.allowed["fmi3SetFloat64"][self.state].issuperset(vrs):
            self.log(ERROR, self.rules.refusal("fmi3SetFloat64", self.state, vrs, values))
            return ERROR
        try:
            self.slave.set_float64(vrs, values)
        except (KeyError, TypeError) as exc:
            self.unknown("fmi3SetFloat64", exc)
            return ERROR
        except BaseException as exc:
            return self.failed("fmi3SetFloat64", exc)
        return OK

    set_int32 = _common.setter("fmi3SetInt32", "set_int32")
    set_int64 = _common.setter("fmi3SetInt64", "set_int64")
    set_uint64 = _common.setter("fmi3SetUInt64", "set_uint64")
    set_boolean = _common.setter("fmi3SetBoolean", "set_boolean")
    set_string = _common.setter("fmi3SetString", "set_string")
