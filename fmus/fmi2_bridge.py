"""Python half of the project's FMI 2.0 co-simulation binary.

Every FMI 2.0 FMU the project builds carries two pieces of its own instead of
the pythonfmu C++ wrapper: a small C library (``fmus/native/fmi2_python.c``, the
FMU's ``binaries/linux64/<model>.so``) and this module, bundled as
``resources/rendezvous_fmi2_bridge.py`` with ``resources/
rendezvous_fmi_bridge_common.py`` (what the FMI 2.0 and 3.0 bridges share, see
``fmi_bridge_common.py``).  The C side exports the FMI 2.0 functions, finds and
starts a Python runtime if the host has none, and owns everything that is a C
pointer (instances, FMU state handles, strings).  This module owns the Python:

* finding the slave class (a ``pythonfmu.Fmi2Slave`` subclass) in the FMU's
  script and creating it as pythonfmu does (keyword arguments ``instance_name``,
  ``resources``, ``visible``), so FMU scripts stay pythonfmu slaves; the methods
  called are pythonfmu's (``setup_experiment``, ``enter_initialization_mode``,
  ``exit_initialization_mode``, ``do_step``, ``terminate``, ``get_real``/...,
  ``set_real``/..., ``_get_fmu_state``/``_set_fmu_state``/
  ``_fmu_state_to_bytes``/``_fmu_state_from_bytes``); fmi2Reset creates a new
  slave object;
* the FMI 2.0 life cycle: :data:`ALLOWED` says in which states each FMI
  function may be called; any other call returns fmi2Error with a log line and
  changes nothing;
* turning what the slave does into an FMI status (the shared
  ``InstanceBase.failed``): ``do_step`` returning a false value is fmi2Discard,
  an exception with an ``fmi_status`` attribute (the FMU base's ``FmuError``) is
  that status with its message logged, any other exception is fmi2Error with the
  traceback logged, and a ``KeyboardInterrupt`` is fmi2Error too, raised again in
  the host's main thread so that a Python host still sees Ctrl-C;
* log messages: the slave's ``log_queue`` and the bridge's own messages go to
  one list, ``Instance.pending``, that the C side drains into the host's FMI
  logger after every call.

An fmi2Error returned here means "this call failed and changed nothing": the
instance stays in its state and may go on (the FMU base validates before it
applies anything).  fmi2Fatal is reserved for the C side (no Python).

Every method the C side calls returns an ``int`` status, or, for the ones that
return a value (getters, states, bytes), the value or None on failure (then
fmi2Error, with the reason logged).
"""

from __future__ import annotations

import importlib.util
import operator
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
OK, DISCARD, ERROR = _common.OK, _common.DISCARD, _common.ERROR

# Life-cycle states of an instance (FMI 2.0, section 4.2.4, co-simulation).
INSTANTIATED, INITIALIZATION, STEP, TERMINATED = _common.STATES
STATES = _common.STATES
_ALL = frozenset(STATES)

#: FMI function -> the states in which it may be called.  Deviations from the
#: standard's table, each on the permissive side: getters are also allowed in
#: the instantiated state (they return start values), fmi2Terminate also in
#: initialization mode, and after fmi2Discard from fmi2DoStep the instance stays
#: in step mode (the FMU base keeps state and outputs at their last good values,
#: so the master may retry).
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


def new_instance(module_name, instance_name, resources, logging_on, visible, site_dirs,
                 own_interpreter):
    """(Instance, None), or (None, what went wrong with its traceback): the C side's
    fmi2Instantiate."""
    try:
        _common.prepare_runtime(resources, site_dirs, own_interpreter)
        from pythonfmu import Fmi2Slave

        cls = _common.find_slave_class(module_name, Fmi2Slave, "pythonfmu.Fmi2Slave")
        return Instance(cls, instance_name, resources, logging_on, visible), None
    except BaseException as exc:
        return None, _common.describe_failure(module_name, exc)


class Instance(_common.InstanceBase):
    """One FMI 2.0 co-simulation instance: the slave object and its life cycle."""

    STATES = STATES
    ALLOWED = ALLOWED
    SET_KEY = "fmi2Set"
    STATE_FUNCTIONS = ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2SerializeFMUstate",
                       "fmi2DeSerializeFMUstate")

    def __init__(self, slave_class, instance_name, resources, logging_on, visible):
        super().__init__(slave_class, instance_name, resources, logging_on, visible)
        self._layout = None     # the Real variables the C side buffers (buffer_layout)
        self._store = None
        self._outputs = self._all = None
        self.create()

    def create(self, **kwargs):
        slave = super().create(**kwargs)
        if self._layout is not None:    # fmi2Reset: the same class, the same layout
            self._store = slave.value_buffer()[5]
        return slave

    # ----------------------------------------------------------- life cycle
    def set_debug_logging(self, on):
        self.logging_on = bool(on)
        return OK

    def setup_experiment(self, tolerance, start, stop):
        status = self.call("fmi2SetupExperiment", "fmi2SetupExperiment",
                           self.slave.setup_experiment, start, stop, tolerance)
        if status == OK:
            self.time = start
        return status

    def _transition(self, function, method, new_state):
        status = self.call(function, function, method)
        if status == OK:
            self.state = new_state
        return status

    def enter_initialization_mode(self):
        return self._transition("fmi2EnterInitializationMode",
                                self.slave.enter_initialization_mode, INITIALIZATION)

    def exit_initialization_mode(self):
        return self._transition("fmi2ExitInitializationMode",
                                self.slave.exit_initialization_mode, STEP)

    def terminate(self):
        return self._transition("fmi2Terminate", self.slave.terminate, TERMINATED)

    def reset(self):
        try:
            self.create()
        except BaseException as exc:
            return self.failed("fmi2Reset", exc)
        self.state = INSTANTIATED
        self.time = None
        return OK

    def do_step(self, t, h):
        if self.state != STEP:
            return self.refuse("fmi2DoStep")
        try:
            ok = self.slave.do_step(t, h)
        except BaseException as exc:
            return self.failed("fmi2DoStep", exc)
        if not ok:
            return DISCARD
        self.time = t + h
        return OK

    # ------------------------------------------------ the values kept in C
    # The C side (fmi2_python.c) keeps the Real variables and the Integer outputs of
    # a slave that offers ``value_buffer()`` (the FMU base) in a buffer of its own,
    # once the instance has stepped: fmi2GetReal, fmi2SetReal of the Real inputs and
    # fmi2GetInteger of the outputs are then served in C, and this one call per step
    # receives the inputs set since the last step and returns the outputs.  When the
    # C side has made doStep's checks itself (the slave's buffered_step), the call is
    # step_checked, straight to the slave's step.  See docs/fmu-binary.md, "The values
    # in C".
    def buffer_layout(self):
        """``(vrs, Real input names, n_outputs, n_inputs, n_integer_outputs, checks)``
        of the buffered variables (the outputs, Integer ones last, then the Real
        inputs, then the Real parameters), or None if the slave offers no buffer.
        ``checks`` is the slave's ``buffered_step()`` (the input bounds, the largest
        step size, the time tolerance: the checks of doStep the C side makes itself
        before it calls :meth:`step_checked`), or None if it offers none."""
        layout = getattr(self.slave, "value_buffer", None)
        if layout is None:
            return None
        vrs, names, n_out, n_int, n_in, store = layout()
        self._layout = (tuple(names), n_out)
        self._store = store
        self._outputs = _tuple_getter(names[:n_out])
        self._all = _tuple_getter(names)
        plan = getattr(self.slave, "buffered_step", None)
        checks = plan() if plan is not None else None
        return list(vrs), list(names[n_out:n_out + n_in]), n_out, n_in, n_int, checks

    def _clock(self):
        """The time the next doStep must continue for the C side's checks to stand
        for the slave's (:meth:`step_checked`), or None."""
        if self.state != STEP:
            return None
        clock = getattr(self.slave, "step_clock", None)
        return clock() if clock is not None else None

    def do_step_buffered(self, t, h, inputs, full):
        """fmi2DoStep with the buffer: store ``inputs`` (a dict of Real input name ->
        value set in C since the last step, or None), step, and return
        ``(status, values, clock)``: after an OK step the outputs (all the Real values
        if ``full``), after a step that leaves the instance in step mode (discard) all
        of them, otherwise None (the C side then stops serving from its buffer);
        ``clock`` is :meth:`_clock` after the step (None: the next step comes here
        again)."""
        if inputs is not None:          # the C side buffers only in step mode
            self._store.update(inputs)
        if self.state != STEP:
            return self.refuse("fmi2DoStep"), None, None
        try:
            ok = self.slave.do_step(t, h)
        except BaseException as exc:
            return self.failed("fmi2DoStep", exc), None, None
        if ok:
            self.time = t + h
            if not full:
                return OK, self._outputs(self._store), self._clock()
            status = OK
        else:
            status = DISCARD
        if self.state != STEP or self._store is None:
            return status, None, None
        return status, self._all(self._store), self._clock()

    def step_checked(self, t, h, inputs):  # hot: called every step
        """fmi2DoStep whose checks the C side has made on the values it holds (the
        instance in step mode, the slave's ``step_clock()`` not None, the time, the
        step size and every input as the slave's ``buffered_step()`` says): store
        ``inputs`` (every Real input by name) and advance the slave.  The outputs'
        tuple after an OK step, else the status (discard: the step was rejected,
        logged, values as they were)."""
        self._store.update(inputs)
        slave = self.slave
        try:
            out = slave.advance_checked(t, h, inputs)
        except Exception as exc:        # as the slave's do_step says it
            slave.step_failed(t, exc)
            return DISCARD
        except BaseException as exc:
            return self.failed("fmi2DoStep", exc)
        if out is None:
            return DISCARD
        self.time = t + h
        return out

    # ------------------------------------------------------------ variables
    def get_real(self, vrs):            # hot: called every step
        try:
            return self.slave.get_real(vrs)
        except BaseException as exc:
            self.failed("fmi2GetReal", exc)
            return None

    get_integer = _common.getter("fmi2GetInteger", "get_integer")
    get_boolean = _common.getter("fmi2GetBoolean", "get_boolean")
    get_string = _common.getter("fmi2GetString", "get_string")

    def set_real(self, vrs, values):    # hot: called every step
        if self.state == TERMINATED:
            return self.refuse("fmi2SetReal")
        try:
            self.slave.set_real(vrs, values)
        except BaseException as exc:
            return self.failed("fmi2SetReal", exc)
        return OK

    set_integer = _common.setter("fmi2SetInteger", "set_integer")
    set_boolean = _common.setter("fmi2SetBoolean", "set_boolean")
    set_string = _common.setter("fmi2SetString", "set_string")


def _tuple_getter(names):
    """A function of a dict giving the tuple of its values at ``names`` (in C:
    ``operator.itemgetter``, which returns a bare value for one name)."""
    if len(names) >= 2:
        return operator.itemgetter(*names)
    if names:
        one = operator.itemgetter(names[0])
        return lambda store: (one(store),)
    return lambda store: ()
