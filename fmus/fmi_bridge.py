"""The Python half of the FMUs' binaries, for both FMI versions.

Bundled into every FMU as ``resources/rendezvous_fmi_bridge.py``.  The C side
(``fmus/native/fmi2_python.c`` or ``fmi3_python.c``, the FMU's binary) exports the FMI
functions, finds or starts a Python runtime, owns every C pointer (instances, FMU
state handles, strings), loads this module by path (so two FMUs of different builds
in one process never share one copy) and calls its version's factory,
:func:`new_fmi2_instance` or :func:`new_fmi3_instance`.  The slave is the FMU script's
FMU base slave in both versions.  What does not depend on the FMI version is written
once, in :class:`InstanceBase`:

* the status codes (the same numbers in FMI 2.0 and 3.0) and the log message
  the C side drains (:class:`LogMessage`, :attr:`InstanceBase.pending`);
* making the FMU's resources and, in an interpreter an FMU binary started, the
  build-time Python's site folders importable (:func:`prepare_runtime`);
* finding the slave class of the FMU script (:func:`find_slave_class`);
* the status contract (:meth:`InstanceBase.failed`): an exception with an integer
  ``fmi_status`` is that status with its message logged, ``KeyboardInterrupt`` is
  an error and the interrupt is raised again in the host's main thread, any other
  exception is an error with its traceback logged;
* the co-simulation life cycle (:data:`STATES`) and its one table of allowed
  states (:data:`ALLOWED`);
* the one step path (:meth:`InstanceBase.step`): the inputs the C side kept since
  the last step handed to the slave, the slave's step, its outputs handed back;
* the FMU state as the bridge saves it, ``(life-cycle state, time, slave state)``,
  and its serialisation: a first line ``rendezvous-fmu-state <SHA-256 of the
  rest>``, then ``<state>\\n<repr(time) or empty>\\n<slave bytes>``.  The digest
  makes a state that was altered after serialisation (a flipped digit still
  parses as a valid, different state) an error instead of a silent change; every
  part is then checked before anything is applied.

Each version's ``Instance`` (:class:`Fmi2Instance`, :class:`Fmi3Instance`) adds its
functions' names, the calls whose arguments differ and its type names.  Every method
the C side calls returns an ``int`` status, or, for the ones that return a value
(getters, states, bytes), the value or None on failure (then an error, with the
reason logged).
"""

from __future__ import annotations

import filecmp
import hashlib
import importlib
import importlib.machinery
import importlib.util
import inspect
import math
import os
import sys
import traceback

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4

#: First word of a serialized FMU state (the digest follows it).
STATE_MAGIC = b"rendezvous-fmu-state"

# Life-cycle states of a co-simulation instance (FMI 2.0 section 4.2.4; FMI 3.0
# section 4.2 without event mode).
INSTANTIATED = "instantiated"
INITIALIZATION = "initialization mode"
STEP = "step mode"
TERMINATED = "terminated"
STATES = (INSTANTIATED, INITIALIZATION, STEP, TERMINATED)

CATEGORY = {OK: "logAll", WARNING: "logStatusWarning", DISCARD: "logStatusDiscard",
            ERROR: "logStatusError", FATAL: "logStatusFatal"}


class LogMessage:
    """One message for the host's logger (the attributes pythonfmu's LogMsg has)."""

    __slots__ = ("status", "category", "msg", "debug")

    def __init__(self, status, category, msg, debug=False):
        self.status = status
        self.category = category
        self.msg = msg
        self.debug = debug


#: The folder, beside a self-contained FMU's site-packages, of its placeholder
#: modules (stand-ins for packages its own packages import and it never uses).
PLACEHOLDERS = "rendezvous_placeholders"


class RuntimeMismatch(ImportError):
    """The Python running the FMU cannot serve its bundled packages (message says why
    and what to do)."""


def prepare_runtime(resources, site_dirs, own_interpreter):
    """Make the FMU's resources folder importable.  In an interpreter that an FMU
    binary started (a host without Python), also add the site folders of the
    Python the FMU was built with (third-party packages).  A self-contained FMU's
    own packages (its site folder lies in its resources) are imported now, from that
    folder, in any interpreter (:func:`import_own_packages`)."""
    if own_interpreter:
        sys._rendezvous_fmu_embedded = True
    embedded = getattr(sys, "_rendezvous_fmu_embedded", False)
    if embedded:
        import site

        for d in site_dirs:
            if d not in sys.path:
                site.addsitedir(d)
    if resources and resources not in sys.path:
        sys.path.insert(0, resources)
    root = os.path.realpath(resources) + os.sep if resources else None
    for d in site_dirs:
        if root and os.path.realpath(d).startswith(root):
            import_own_packages(d)


def _bundled_versions(folder):
    """The CPython versions ("3.12") whose extension modules the package folder has."""
    found = set()
    for name in os.listdir(folder):
        tag = name.split(".")[1] if name.endswith(".so") and name.count(".") >= 2 else ""
        if tag.startswith("cpython-3") and tag[8:].split("-")[0].isdigit():
            found.add(int(tag[8:].split("-")[0][1:]))
    return [f"3.{m}" for m in sorted(found)]


def _same_package(module, folder):
    """Whether the imported package ``module`` is the one in ``folder``: imported from
    it, or from a folder whose ``__init__.py`` and extension modules for this Python
    (the installed package's may lack the version in their names) are the same files
    (another copy of the same FMU, or the installed release it was built from)."""
    where = os.path.dirname(os.path.realpath(getattr(module, "__file__", None) or "/"))
    if where == os.path.realpath(folder):
        return True
    own = importlib.machinery.EXTENSION_SUFFIXES[0]
    for name in os.listdir(folder):
        if name != "__init__.py" and not name.endswith(own):
            continue
        copies = [os.path.join(where, name), os.path.join(where, name.split(".")[0] + ".so")]
        if not any(os.path.isfile(c) and filecmp.cmp(c, os.path.join(folder, name), shallow=False)
                   for c in copies):
            return False
    return True


def import_own_packages(site_dir):
    """Import every package of a self-contained FMU's ``site_dir`` from it, before the
    FMU's code asks for them by name (so that its code gets these, the ones it was
    built and tested with, whatever the host's interpreter has on its path).  A
    package they import that the interpreter lacks is stood in for by the FMU's
    placeholder for that import only: the placeholder never takes the place of a
    package the interpreter has (its numpy), and is gone from ``sys.modules``
    afterwards.  Raises RuntimeMismatch when the interpreter cannot load them."""
    placeholders = os.path.join(os.path.dirname(site_dir), PLACEHOLDERS)
    packages = sorted(n for n in os.listdir(site_dir)
                      if os.path.isfile(os.path.join(site_dir, n, "__init__.py")))
    stand_ins = {}
    if os.path.isdir(placeholders):
        for name in sorted(os.listdir(placeholders)):
            init = os.path.join(placeholders, name, "__init__.py")
            if not os.path.isfile(init) or name in sys.modules \
                    or importlib.util.find_spec(name) is not None:
                continue
            spec = importlib.util.spec_from_file_location(name, init)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            stand_ins[name] = sys.modules[name] = module
    added = site_dir not in sys.path
    if added:
        sys.path.insert(0, site_dir)
    try:
        for name in packages:
            folder = os.path.join(site_dir, name)
            have = sys.modules.get(name)
            if have is not None:
                if not _same_package(have, folder):
                    raise RuntimeMismatch(
                        f"this process has already imported another build of the package "
                        f"{name!r} (from {getattr(have, '__file__', None) or 'elsewhere'}), "
                        f"and this self-contained FMU carries its own {name} (one process "
                        f"holds only one): run the FMU in a process that has not imported "
                        f"{name}, or in a host without Python")
                continue
            try:
                importlib.import_module(name)
            except ImportError as exc:
                versions = _bundled_versions(folder)
                here = ".".join(map(str, sys.version_info[:2]))
                if versions and here not in versions:
                    raise RuntimeMismatch(
                        f"this self-contained FMU carries {name} for CPython "
                        f"{', '.join(versions)}, and the Python running it is {here} "
                        f"({sys.executable}): run it in a host of one of those versions, "
                        f"or in a host without Python (it then starts its own)") from exc
                raise
    finally:
        if added and site_dir in sys.path:
            sys.path.remove(site_dir)
        for name, module in stand_ins.items():
            if sys.modules.get(name) is module:
                del sys.modules[name]


def find_slave_class(module_name, base, base_label):
    """The most derived subclass of ``base`` defined in the FMU's script."""
    module = importlib.import_module(module_name)
    found = [c for c in vars(module).values()
             if inspect.isclass(c) and issubclass(c, base) and c is not base
             and c.__module__ == module.__name__]
    if not found:
        raise LookupError(f"the FMU script {module_name}.py defines no {base_label} subclass")
    found.sort(key=lambda c: len(c.__mro__), reverse=True)
    return found[0]


def describe_failure(module_name, exc):
    """The message of an instantiation that failed with ``exc``, with its traceback."""
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    text = f"cannot create the slave of {module_name}.py: {type(exc).__name__}: {exc}"
    if isinstance(exc, ModuleNotFoundError) and exc.name:
        package = exc.name.split(".")[0]
        text += (f". The FMU needs the Python package {package!r}, which the Python "
                 f"running it (Python {sys.version.split()[0]}, {sys.prefix}) lacks: "
                 f"install {package} into that Python (pip install {package}), or use "
                 f"the self-contained FMU ('rendezvous build --self-contained')")
    return f"{text}\n{tb}"


def finite(x):
    """True for a real number (not bool) that is finite."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


_ALL = frozenset(STATES)

#: The co-simulation life cycle of both FMI versions, one table: each call (named
#: without its version's prefix) -> the states it may be made in.  Any other call is
#: an error with a log line and changes nothing.  Deviations from the standard's
#: tables, each on the permissive side: getters also in the instantiated state (they
#: return start values), Terminate also in initialization mode, and after a discard
#: from DoStep the instance stays in step mode (the FMU base keeps state and outputs
#: at their last good values, so the master may retry).  FMU states may be got, set
#: and serialized in every state.
ALLOWED = {
    "SetupExperiment": frozenset({INSTANTIATED}),
    "EnterInitializationMode": frozenset({INSTANTIATED}),
    "ExitInitializationMode": frozenset({INITIALIZATION}),
    "Terminate": frozenset({INITIALIZATION, STEP}),
    "Reset": _ALL,
    "Get": _ALL,
    "Set": frozenset({INSTANTIATED, INITIALIZATION, STEP}),
    "DoStep": frozenset({STEP}),
}
_DO_STEP = ALLOWED["DoStep"]


def _new_instance(instance_class, module_name, instance_name, resources, logging_on, visible,
                  site_dirs, own_interpreter):
    """(instance_class(...), None), or (None, what went wrong with its traceback): the
    C side's instantiation.  The slave class is the FMU script's ``pythonfmu.Fmi2Slave``
    subclass (the FMU base's), for both FMI versions."""
    try:
        prepare_runtime(resources, site_dirs, own_interpreter)
        from pythonfmu import Fmi2Slave

        cls = find_slave_class(module_name, Fmi2Slave, "pythonfmu.Fmi2Slave")
        return instance_class(cls, instance_name, resources, logging_on, visible), None
    except BaseException as exc:
        return None, describe_failure(module_name, exc)


def getter(kind, name):
    """A bridge getter ``get_<name>(vrs)``: the slave's getter of ``kind`` (``real``,
    ``integer``, ``boolean``, ``string``) through :meth:`InstanceBase.get`, the FMI
    function ``Get<name>`` in messages."""
    def get(self, vrs):
        return self.get(f"{self.PREFIX}Get{name}", getattr(self.slave, f"get_{kind}"), vrs)
    get.__name__ = get.__qualname__ = f"get_{name.lower()}"
    return get


def setter(kind, name):
    """A bridge setter ``set_<name>(vrs, values)``: the slave's setter of ``kind``
    through :meth:`InstanceBase.set`."""
    def set_(self, vrs, values):
        return self.set(f"{self.PREFIX}Set{name}", getattr(self.slave, f"set_{kind}"), vrs,
                        values)
    set_.__name__ = set_.__qualname__ = f"set_{name.lower()}"
    return set_


class InstanceBase:
    """One FMU instance: the slave object (an FMU base slave), its log and its life
    cycle, for either FMI version.

    A version's bridge derives its ``Instance`` from this class, sets :attr:`PREFIX`
    (``fmi2``/``fmi3``: the FMI functions' names in messages) and
    :attr:`STATE_FUNCTIONS` (the names of get/set/serialize/deserialize FMU state),
    and adds the FMI calls whose arguments differ between the versions and its
    getters and setters by its type names.
    """

    PREFIX = ""
    STATES = STATES
    ALLOWED = ALLOWED
    STATE_FUNCTIONS = ("GetFMUState", "SetFMUState", "SerializeFMUState",
                       "DeserializeFMUState")

    def __init__(self, slave_class, instance_name, resources, logging_on, visible):
        self.slave_class = slave_class
        self.instance_name = instance_name
        self.resources = resources
        self.visible = bool(visible)
        self.logging_on = bool(logging_on)
        #: messages for the host's logger, drained by the C side after every call
        self.pending = []
        self.state = self.STATES[0]
        self._timed = False     # time set (an experiment set up or a timed state set)
        self.slave = None
        #: the slave's step ``(t, h, inputs)``, which the C side calls for every doStep
        #: (``step_raised`` if it raises), and its buffered values
        self._step = self._buffered = None
        self.create()

    # ---------------------------------------------------------------- helpers
    def create(self, **kwargs):
        """A new slave object; its log queue becomes :attr:`pending`."""
        slave = self.slave_class(instance_name=self.instance_name, resources=self.resources,
                                 visible=self.visible, **kwargs)
        self.pending.extend(slave.log_queue)
        slave.log_queue = self.pending
        self.slave = slave
        if getattr(slave, "value_buffer", None) is not None:
            slave.step_refused = self.step_refused
            self._step, self._buffered = slave.step, slave.buffered_values
            self._plain = False
        else:                   # a plain pythonfmu slave: nothing buffered
            self._step, self._buffered = _plain_step(self), tuple
            self._plain = True
        return slave

    def log(self, status, msg):
        self.pending.append(LogMessage(status, CATEGORY[status], msg))

    def refuse(self, function):
        self.log(ERROR, f"{function} is not allowed in state '{self.state}'; call ignored")
        return ERROR

    def failed(self, function, exc):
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

    def call(self, key, method, *args, new_state=None):
        """``method(*args)`` if the call ``key`` (of :data:`ALLOWED`) is allowed now:
        its status; on success the instance goes to ``new_state`` (if given)."""
        function = self.PREFIX + key
        if self.state not in self.ALLOWED[key]:
            return self.refuse(function)
        try:
            method(*args)
        except BaseException as exc:
            return self.failed(function, exc)
        if new_state is not None:
            self.state = new_state
        return OK

    # ----------------------------------------------------------- life cycle
    def set_debug_logging(self, on):
        self.logging_on = bool(on)
        return OK

    def _start(self, key, start, stop, tolerance):
        """The slave's experiment (start time; stop time and tolerance unused), set by
        the call ``key``."""
        status = self.call(key, self.slave.setup_experiment, start, stop, tolerance)
        if status == OK:
            self.time = start
        return status

    @property
    def time(self):
        """The instance's time: None until an experiment is set up, else the slave's
        clock (the FMU base's ``_time``: the start time, then the end of the last step
        taken, or a restored state's time)."""
        return self.slave._time if self._timed else None

    @time.setter
    def time(self, value):
        self._timed = value is not None
        if self._timed and self._plain:     # a plain slave's clock: kept on it here
            self.slave._time = value

    def exit_initialization_mode(self):
        return self.call("ExitInitializationMode", self.slave.exit_initialization_mode,
                         new_state=STEP)

    def terminate(self):
        return self.call("Terminate", self.slave.terminate, new_state=TERMINATED)

    def reset(self):
        try:
            self.create()
        except BaseException as exc:
            return self.failed(self.PREFIX + "Reset", exc)
        self.state = INSTANTIATED
        self.time = None
        return OK

    # ------------------------------------------------------------ the step
    # The C side keeps the Real variables and the Integer outputs of the slave (its
    # ``value_buffer()``) in a buffer of its own, once the instance has stepped: the
    # getters of the Real variables and Integer outputs and the setter of the Real
    # inputs are then served in C, and every doStep is one call of step(), which
    # receives the inputs set since the last step and returns the outputs.  See
    # docs/fmu-binary.md, "One doStep".
    def buffer_layout(self):
        """``(vrs, Real input names, n_outputs, n_inputs, n_integer_outputs)`` of the
        buffered variables (the outputs, Integer ones last, then the Real inputs, then
        the Real parameters): the slave's ``value_buffer()``, or nothing buffered for a
        slave that offers none."""
        layout = getattr(self.slave, "value_buffer", None)
        if layout is None:
            return [], [], 0, 0, 0
        vrs, names, n_out, n_int, n_in, _ = layout()
        return list(vrs), list(names[n_out:n_out + n_in]), n_out, n_in, n_int

    # fmi2DoStep / fmi3DoStep: the C side calls the slave's step (:attr:`_step`)
    # itself, with the inputs (while the C side's buffer is valid a dict of every Real
    # input name -> its value there, else None): the outputs' tuple after a step
    # taken, None for a step rejected (discard: logged, values as they were), or the
    # status of :meth:`step_refused`.
    def step_refused(self):
        """The life-cycle check of doStep (:data:`ALLOWED`), made by the slave's step
        when it finds the slave outside step mode: ERROR (logged) if doStep is not
        allowed in this state, else None (the slave's mode says why)."""
        if self.state not in _DO_STEP:
            return self.refuse(self.PREFIX + "DoStep")
        return None

    def step_raised(self, exc):
        """The status of the exception ``exc`` escaping the slave's step."""
        return self.failed(self.PREFIX + "DoStep", exc)

    def buffered_values(self):
        """Every buffered value (the C side's buffer refilled after a rejected step),
        or None outside step mode."""
        return self._buffered() if self.state == STEP else None

    # ------------------------------------------------------------ variables
    def get_real(self, vrs):            # hot: called every step
        try:
            return self.slave.get_real(vrs)
        except BaseException as exc:
            self.failed(self.PREFIX + self.REAL_GET, exc)
            return None

    def set_real(self, vrs, values):    # hot: called every step
        if self.state == TERMINATED:
            return self.refuse(self.PREFIX + self.REAL_SET)
        try:
            self.slave.set_real(vrs, values)
        except BaseException as exc:
            return self.failed(self.PREFIX + self.REAL_SET, exc)
        return OK

    REAL_GET, REAL_SET = "GetReal", "SetReal"
    # the same names in both versions
    get_boolean = getter("boolean", "Boolean")
    get_string = getter("string", "String")
    set_boolean = setter("boolean", "Boolean")
    set_string = setter("string", "String")

    def get(self, function, method, vrs):
        """``method(vrs)``, or None (logged) if it raised."""
        try:
            return method(vrs)
        except BaseException as exc:
            self.failed(function, exc)
            return None

    def set(self, function, method, vrs, values):
        """``method(vrs, values)`` if setting is allowed now: its status."""
        if self.state not in self.ALLOWED["Set"]:
            return self.refuse(function)
        try:
            method(vrs, values)
        except BaseException as exc:
            return self.failed(function, exc)
        return OK

    # ------------------------------------------------------------ FMU state
    def get_state(self):
        """(life-cycle state, time, slave state), or None (logged)."""
        try:
            return (self.state, self.time, self.slave._get_fmu_state())
        except BaseException as exc:
            self.failed(self.STATE_FUNCTIONS[0], exc)
            return None

    def _checked_head(self, state, time):
        if state not in self.STATES:
            raise ValueError(f"unknown life-cycle state {state!r}")
        if time is not None and not finite(time):
            raise ValueError(f"time {time!r} is not a finite number")
        return self.STATES[self.STATES.index(state)], (None if time is None else float(time))

    def set_state(self, saved):
        function = self.STATE_FUNCTIONS[1]
        try:
            state, time, slave_state = saved
            state, time = self._checked_head(state, time)
        except BaseException:
            self.log(ERROR, f"{function}: not a state of this FMU; state unchanged")
            return ERROR
        try:
            self.slave._set_fmu_state(slave_state)
        except BaseException as exc:
            return self.failed(function, exc)
        self.state = state
        self.time = time
        return OK

    def serialize(self, saved):
        try:
            state, time, slave_state = saved
            body = self.slave._fmu_state_to_bytes(slave_state)
            head = f"{state}\n{'' if time is None else repr(float(time))}\n".encode("utf-8")
            rest = head + bytes(body)
            return STATE_MAGIC + b" " + hashlib.sha256(rest).hexdigest().encode() + b"\n" + rest
        except BaseException as exc:
            self.failed(self.STATE_FUNCTIONS[2], exc)
            return None

    def deserialize(self, data):
        function = self.STATE_FUNCTIONS[3]
        try:
            first, rest = bytes(data).split(b"\n", 1)
            magic, digest = first.split(b" ")
        except Exception:
            magic = digest = rest = None
        if magic != STATE_MAGIC:
            self.log(ERROR, f"{function}: the bytes are not a serialized state of this FMU")
            return None
        if digest != hashlib.sha256(rest).hexdigest().encode():
            self.log(ERROR, f"{function}: the serialized state was altered after it was "
                            f"written (its SHA-256 does not match); state unchanged")
            return None
        try:
            state, time, body = rest.split(b"\n", 2)
            state, time = self._checked_head(state.decode("utf-8"),
                                             float(time) if time else None)
        except Exception:
            self.log(ERROR, f"{function}: the bytes are not a serialized state of this FMU")
            return None
        try:
            return (state, time, self.slave._fmu_state_from_bytes(body))
        except BaseException as exc:
            self.failed(function, exc)
            return None


def _plain_step(instance):
    """The step of a slave that is not an FMU base slave (no buffered values): the
    life cycle checked, then pythonfmu's ``do_step``, the empty tuple of outputs if it
    was taken."""
    def step(t, h, inputs):
        status = instance.step_refused()
        if status is not None:
            return status
        if not instance.slave.do_step(t, h):
            return None
        instance.time = t + h
        return ()
    return step


# ------------------------------------------------------------ the two FMI versions
class Fmi2Instance(InstanceBase):
    """One FMI 2.0 co-simulation instance."""

    PREFIX = "fmi2"
    STATE_FUNCTIONS = ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2SerializeFMUstate",
                       "fmi2DeSerializeFMUstate")

    def setup_experiment(self, tolerance, start, stop):
        return self._start("SetupExperiment", start, stop, tolerance)

    def enter_initialization_mode(self):
        return self.call("EnterInitializationMode", self.slave.enter_initialization_mode,
                         new_state=INITIALIZATION)

    get_integer = getter("integer", "Integer")
    set_integer = setter("integer", "Integer")


class Fmi3Instance(InstanceBase):
    """One FMI 3.0 co-simulation instance (without event mode): the experiment comes
    with fmi3EnterInitializationMode, the types are FMI 3.0's (``Float64``, ``Int32``,
    ``Boolean``, ``String``: the FMU base's Real, Integer, Boolean and String), and
    ``time`` is the independent variable FMI 3.0 asks for."""

    PREFIX = "fmi3"
    STATE_FUNCTIONS = ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3SerializeFMUState",
                       "fmi3DeserializeFMUState")
    REAL_GET, REAL_SET = "GetFloat64", "SetFloat64"

    def create(self, **kwargs):
        slave = super().create(**kwargs)
        slave.fmi_prefix = self.PREFIX
        #: the independent variable's value reference (fmus/fmi3_description.py:
        #: the one after the FMU's variables, which pythonfmu numbers from 0)
        self.time_vr = len(slave.vars)
        return slave

    def enter_initialization_mode(self, tolerance, start, stop):
        status = self._start("EnterInitializationMode", start, stop, tolerance)
        if status != OK:
            return status
        return self.call("EnterInitializationMode", self.slave.enter_initialization_mode,
                         new_state=INITIALIZATION)

    def get_float64(self, vrs):         # hot until the values are kept in C
        try:
            return self.slave.get_real(vrs)
        except BaseException as exc:
            if self.time_vr not in vrs:
                self.failed("fmi3GetFloat64", exc)
                return None
        # the independent variable among them: the instance's time
        time = self.time if self.time is not None else 0.0
        values = self.get_real([vr for vr in vrs if vr != self.time_vr])
        if values is None:
            return None
        values = iter(values)
        return [time if vr == self.time_vr else next(values) for vr in vrs]

    def set_float64(self, vrs, values):
        if self.time_vr in vrs and self.state != TERMINATED:
            self.log(ERROR, "fmi3SetFloat64: time is the independent variable and cannot be "
                            "set (it advances with fmi3DoStep); nothing set")
            return ERROR
        return self.set_real(vrs, values)

    get_int32 = getter("integer", "Int32")
    set_int32 = setter("integer", "Int32")


def new_fmi2_instance(*args):
    """(Fmi2Instance, None), or (None, what went wrong): the C side's fmi2Instantiate."""
    return _new_instance(Fmi2Instance, *args)


def new_fmi3_instance(*args):
    """(Fmi3Instance, None), or (None, what went wrong): fmi3InstantiateCoSimulation."""
    return _new_instance(Fmi3Instance, *args)
