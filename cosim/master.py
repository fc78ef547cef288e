"""A generic fixed-step co-simulation master on fmpy.

It loads FMI 2.0 co-simulation FMUs, instantiates each as often as asked, sets
parameters, connects outputs to inputs by name, steps every instance at a fixed
communication step (time = step count x step, so there is no drift), records chosen
variables and stops when a caller's condition says so.  It knows nothing about what
the FMUs compute.

Coupling
--------
*Jacobi* (default): at each communication point every input is set from the outputs
all instances had at that point, then every instance steps.  Each connection
therefore carries a delay of one step.
*Gauss-Seidel*: instances step one after another in a given order, each reading
the outputs its sources have *after* their step, when they come earlier in the order.

Stepping
--------
A run steps through one :class:`cosim.stepper.StepLoop`, chosen once as it starts:
the C loop, one ctypes call a communication step into a small C library of the
project's (:mod:`cosim.stepper_library`, ``cosim/native/stepper.c``) that makes every
fmi2SetReal, fmi2DoStep, fmi2GetReal, fmi2GetInteger and fmi2GetBoolean of the step
through the FMUs' own function pointers; or, where that cannot be had (no C compiler,
the environment variable ``RENDEZVOUS_MASTER_LOOP=python``, an instance whose
functions are not those of a loaded library), the Python loop, which makes the same
calls one by one.  Both make the same FMI calls with the same values in the same
order: same results, bit for bit, and the same :class:`FMUFailure` when a call fails
(``Master.step_loop`` says which ran, ``Master.step_loop_why`` why).
"""

from __future__ import annotations

import collections
import ctypes
import difflib
import math
import os
import time
import zipfile
from ctypes import c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

from fmus import scratch

from . import initialization, interrupts, slave as slave_mod, stepper

_STATUS = slave_mod.STATUS


# --- Ctrl-C ----------------------------------------------------------------------------
# While a run steps, a SIGINT is only noted (cosim.interrupts): it is acted on between
# communication steps and between instances as they start, never inside an FMU's code.
#: Hold Ctrl-C back for a block (a file, a cleanup); raised when the block ends.
deferred_interrupt = interrupts.deferred


def _interrupted_in_fmu(log: Sequence[str]) -> bool:
    """The FMU's last words say it stopped for Ctrl-C: the project's FMI wrapper logs
    "interrupted"; pythonfmu's names the KeyboardInterrupt it caught."""
    for line in list(log)[-3:]:
        text = line.split("] ", 1)[-1].strip().lower()
        if text == "interrupted" or text.startswith("interrupted") or \
                "keyboardinterrupt" in text:
            return True
    return False


class MasterError(ValueError):
    """The system is ill-formed: unknown names, mismatched types, causalities or units."""


class FMUFileError(MasterError):
    """An FMU file cannot be opened or loaded: not a zip archive, no or a broken
    modelDescription.xml, a missing or wrong binary, code in it that does not even
    instantiate.  The message is one line; ``log`` holds the FMU's own log, if any."""

    def __init__(self, message: str, log: Sequence[str] = ()):
        super().__init__(message)
        self.log = list(log)


#: Largest modelDescription.xml read, bytes (the project's largest is about 100 kB).
MAX_DESCRIPTION_BYTES = 10 * 1024 * 1024
_FMU_FIX = "delete it (missing FMUs are built again) or rebuild it with rendezvous build"


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _first_error(log: Sequence[str]) -> str:
    """The first line of the last error an FMU logged (no traceback), or a default."""
    for entry in reversed(list(log)):
        if entry.startswith(("[ERROR]", "[FATAL]")):
            return _one_line(entry.split("] ", 1)[1].splitlines()[0])
    return "the FMU returned no instance from its instantiate call (nothing logged)"


def _read_description(comp: "Component"):
    """``comp``'s model description, or :class:`FMUFileError` saying what is wrong."""
    fmu = Path(comp.fmu)
    where = f"instance '{comp.name}': FMU file {fmu}"
    try:
        with zipfile.ZipFile(fmu) as z:
            info = z.getinfo("modelDescription.xml")
    except zipfile.BadZipFile:
        raise FMUFileError(f"{where} is not a zip archive (empty, truncated or another kind "
                           f"of file); {_FMU_FIX}") from None
    except KeyError:
        raise FMUFileError(f"{where} has no modelDescription.xml; {_FMU_FIX}") from None
    except OSError as exc:
        raise FMUFileError(f"{where} cannot be read: {exc.strerror or exc}") from None
    if info.file_size > MAX_DESCRIPTION_BYTES:
        raise FMUFileError(f"{where}: its modelDescription.xml has {info.file_size:,} bytes, "
                           f"more than the {MAX_DESCRIPTION_BYTES:,} read; {_FMU_FIX}")
    try:
        return read_model_description(str(fmu))
    except Exception as exc:    # lxml syntax errors, fmpy's own validation
        raise FMUFileError(f"{where}: its modelDescription.xml is not a valid FMI model "
                           f"description ({_one_line(exc)}); {_FMU_FIX}") from None


class FMUFailure(RuntimeError):
    """An FMU returned a status worse than warning; carries the instance's log."""

    def __init__(self, instance: str, call: str, detail: str, log: Sequence[str]):
        self.instance = instance
        self.call = call
        self.log = list(log)
        text = f"FMU instance '{instance}' failed in {call}: {detail}"
        if self.log:
            text += "\n  log:\n    " + "\n    ".join(self.log[-20:])
        super().__init__(text)


@dataclass
class Component:
    """One FMU instance: a unique name, the FMU file, parameter values by name."""

    name: str
    fmu: str | Path
    parameters: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    """``source`` output to ``target`` input, both written ``instance.variable``."""

    source: str
    target: str


@dataclass
class MasterResult:
    columns: dict              #: "instance.variable" (and "time") -> list of floats
    steps: int
    sim_time: float
    wall_time: float
    stopped: bool              #: the stop condition ended the run
    error: str | None = None   #: an FMU failure or an interruption
    failure: FMUFailure | None = None


# --- the stepping loop both masters run ------------------------------------------------
@dataclass
class RunState:
    """How far a run got: steps done and whether the stop condition ended it (read
    also after the loop raised)."""

    n: int = 0
    stopped: bool = False


def step_count(stop_time: float, h: float) -> int:
    """Steps of ``h`` to reach ``stop_time`` (time is step count x step: no drift)."""
    return int(math.ceil(stop_time / h - 1e-9))


def new_columns(record: Sequence[str]) -> dict:
    """Empty series for "time" and each recorded ``instance.variable``."""
    columns = {"time": []}
    for ref in record:
        columns[ref] = []
    return columns


def interrupted_at(state: RunState, h: float, where: str = "") -> str:
    return f"interrupted at t = {state.n * h:.4f} s{where}"


def drive(state: RunState, h: float, n_steps: int, advance: Callable[[float, float], None],
          watched: Callable[[], dict], snapshot: Callable[[float], None],
          record_every: int = 1, stop_condition: Callable[[float, dict], bool] | None = None,
          progress: Callable[[float, dict], None] | None = None) -> None:
    """The fixed-step loop of :class:`Master` and :class:`cosim.interop.ecos.EcosMaster`.

    ``advance(t, h)`` steps the system from t = n h to (n + 1) h; then ``watched()``
    goes to ``stop_condition(t, watched)`` and, about once per simulated second, to
    ``progress(t, watched)``; ``snapshot(t)`` records a row every ``record_every``
    steps, at the stop and at the last step.  ``state`` counts the steps done, also
    when a step raises (Ctrl-C, a failure): the caller reports those.  A SIGINT noted
    by :func:`cosim.interrupts.held` is raised as KeyboardInterrupt before the next
    step, so a row is never left half recorded."""
    per_second = max(1, int(round(1.0 / h)))
    sigints = interrupts.PENDING
    while state.n < n_steps:
        if sigints:
            raise KeyboardInterrupt
        advance(state.n * h, h)
        state.n += 1
        n = state.n
        t = n * h
        values = watched()
        if stop_condition is not None and stop_condition(t, values):
            state.stopped = True
        if n % record_every == 0 or state.stopped or n == n_steps:
            snapshot(t)
        if progress is not None and n % per_second == 0:
            progress(t, values)
        if state.stopped:
            break


def _unit(variable) -> str | None:
    if getattr(variable, "unit", None):
        return variable.unit
    dt = getattr(variable, "declaredType", None)
    return getattr(dt, "unit", None) if dt is not None else None


def _split(ref: str, what: str) -> tuple[str, str]:
    if "." not in ref:
        raise MasterError(f"{what} '{ref}' must be written 'instance.variable'")
    inst, var = ref.split(".", 1)
    return inst, var


class _Instance:
    """A live FMU instance (FMI 2.0 or 3.0, :mod:`cosim.slave`) with a log kept for
    error reports."""

    def __init__(self, comp: Component, md, unzip_dir: str):
        self.name = comp.name
        self.md = md
        self.parameters = dict(comp.parameters)
        self.vars = {v.name: v for v in md.modelVariables}
        self.log: collections.deque = collections.deque(maxlen=200)
        self.slave = slave_mod.open_slave(md, unzip_dir, comp.name, self.log.append)
        self.fmu = self.slave.fmu       # fmpy's slave object
        #: the FMI functions of a step, by the names of this FMU's version
        self.functions = self.slave.FUNCTIONS
        self.alive = False

    def call(self, what: str, fn, *args):
        try:
            return fn(*args)
        except FMICallException as exc:
            raise FMUFailure(self.name, what, str(exc), self.log) from None
        except Exception as exc:
            raise FMUFailure(self.name, what, f"{type(exc).__name__}: {exc}", self.log) from None

    def start(self, start_time: float) -> None:
        """Instantiate, and enter Initialization Mode with the parameters set (the
        master then passes the connected values on and calls :meth:`exit`)."""
        self.call("instantiate", self.slave.instantiate)
        self.alive = True
        self._enter(start_time)

    def _enter(self, start_time: float) -> None:
        for what, fn, args in self.slave.initialization_calls(start_time):
            self.call(what, fn, *args)
        self.set_parameters()

    def exit(self) -> None:
        self.call("exitInitializationMode", self.fmu.exitInitializationMode)

    def get_real(self, name: str) -> float:
        """One Float variable, by name (Initialization Mode: computed on demand)."""
        vr = self.vars[name].valueReference
        return self.call(f"{self.functions[2]} of {name}", self.slave.getter(slave_mod.FLOAT),
                         [vr])[0]

    def set_real(self, name: str, value: float) -> None:
        vr = self.vars[name].valueReference
        self.call(f"{self.functions[0]} of {name}", self.slave.setter(slave_mod.FLOAT),
                  [vr], [value])

    def set_parameters(self) -> None:
        convert = {slave_mod.FLOAT: float, slave_mod.INT: int, slave_mod.BOOL: bool,
                   slave_mod.STRING: lambda x: x}
        for name, value in self.parameters.items():
            v = self.vars[name]
            kind = slave_mod.kind_of(v)     # one the master handles (Master.check)
            self.call(f"set {name}", self.slave.setter(kind), [v.valueReference],
                      [convert[kind](value)])

    def restart(self, start_time: float) -> None:
        """Reset, then enter Initialization Mode again with the same parameters (the
        master then passes the connected values on and calls :meth:`exit`)."""
        self.call("reset", self.fmu.reset)
        self._enter(start_time)

    # --- the per-step calls, on preallocated ctypes arrays ----------------------
    def prepare(self, vr_real, vr_int, vr_bool, vr_write) -> None:
        """Preallocate value-reference and value arrays for the step loop and bind
        the FMI functions themselves (fmpy's wrappers allocate on every call)."""
        self._n = (len(vr_real), len(vr_int), len(vr_bool), len(vr_write))
        self._vr = ((c_uint * len(vr_real))(*vr_real), (c_uint * len(vr_int))(*vr_int),
                    (c_uint * len(vr_bool))(*vr_bool), (c_uint * len(vr_write))(*vr_write))
        self._buf = ((c_double * len(vr_real))(), (c_int * len(vr_int))(),
                     (self.slave.BOOL_CTYPE * len(vr_bool))(), (c_double * len(vr_write))())
        # getters and setters: fresh function objects without argtypes, called with
        # ctypes objects only (c_void_p, the arrays, c_size_t): fmpy's argtypes
        # convert each array through POINTER.from_param, about 4,500 instructions of
        # a getReal's 19,500 here
        set_f, _, get_f, get_i, get_b = self.functions
        s = self.slave
        self._bare = getattr(self.fmu, "dll", None) is not None
        if self._bare:
            self._get = (s.float_call(get_f), s.float_call(get_i), s.float_call(get_b))
            self._set_real = s.float_call(set_f)
            self._counts = tuple(c_size_t(k) for k in self._n)
        else:
            self._get = (s.getter(slave_mod.FLOAT), s.getter(slave_mod.INT),
                         s.getter(slave_mod.BOOL))
            self._set_real = s.setter(slave_mod.FLOAT)
            self._counts = self._n
        self._component = self._handle = None
        self._do_step = s.step_call()

    def _component_arg(self):
        """The instance handle as the bare functions take it (made again if it changed)."""
        c = self.fmu.component
        if c is not self._component:
            self._component = c
            self._handle = c_void_p(c) if self._bare else c
        return self._handle

    def check_status(self, what: str, status) -> None:
        """Raise FMUFailure naming ``what`` for a status above Warning."""
        if status is not None and status > 1:
            label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
            raise FMUFailure(self.name, what, f"status {status} ({label})", self.log)

    def read(self) -> list:
        c = self.fmu.component
        c = self._handle if c is self._component else self._component_arg()
        n_r, n_i, n_b, _ = self._counts
        out: list = []
        if n_r:
            status = self._get[0](c, self._vr[0], n_r, self._buf[0])
            if status > 1:
                self.check_status(self.functions[2], status)
            out = self._buf[0][:]
        if n_i:
            status = self._get[1](c, self._vr[1], n_i, self._buf[1])
            if status > 1:
                self.check_status(self.functions[3], status)
            out += [float(x) for x in self._buf[1]]
        if n_b:
            status = self._get[2](c, self._vr[2], n_b, self._buf[2])
            if status > 1:
                self.check_status(self.functions[4], status)
            out += [float(bool(x)) for x in self._buf[2]]
        return out

    def write(self, values) -> None:
        buf = self._buf[3]
        buf[:] = values
        c = self.fmu.component
        c = self._handle if c is self._component else self._component_arg()
        status = self._set_real(c, self._vr[3], self._counts[3], buf)
        if status > 1:
            self.check_status(self.functions[0], status)

    def writer(self, pick: Callable[[list], tuple]) -> Callable[[list], None]:
        """``write(flat)``: set the connected inputs to ``pick(flat)``, as :meth:`write`
        does, with everything looked up once (the handle may not change while it runs:
        a run does not reset)."""
        if not self._bare:
            return lambda flat: self.write(pick(flat))
        buf, vrs, count, set_real = self._buf[3], self._vr[3], self._counts[3], self._set_real
        c = self._component_arg()
        check = self.check_status
        name = self.functions[0]

        def write(flat):
            buf[:] = pick(flat)
            status = set_real(c, vrs, count, buf)
            if status > 1:
                check(name, status)
        return write

    def reader(self, offset: int) -> Callable[[list], None]:
        """``read(flat)``: the outputs :meth:`read` gives, put into ``flat`` from
        ``offset`` on."""
        n = sum(self._n[:3])
        end = offset + n
        if n == 0:
            return stepper.nothing
        if not (self._bare and n == self._n[0]):    # Integer or Boolean outputs too
            def read_any(flat):
                flat[offset:end] = self.read()
            return read_any
        buf, vrs, count, get_real = self._buf[0], self._vr[0], self._counts[0], self._get[0]
        c = self._component_arg()
        check = self.check_status
        name = self.functions[2]

        def read(flat):
            status = get_real(c, vrs, count, buf)
            if status > 1:
                check(name, status)
            flat[offset:end] = buf
        return read

    def native_spec(self, offset: int, sources: Sequence[int]) -> tuple | None:
        """This instance as :class:`cosim.stepper.CLoop` takes it (its FMI version, the
        handle, the addresses of its FMI functions, its value references;
        ``sources``: the flat index feeding each written input), or None if its
        functions are not the bare ones of a loaded library."""
        if not self._bare:
            return None
        fns = [self.slave.bare(name) for name in self.functions]
        return (self.slave.version, self._component_arg(),
                [ctypes.cast(f, c_void_p).value for f in fns],
                offset, list(self._vr[3]), list(sources), list(self._vr[0]),
                list(self._vr[1]), list(self._vr[2]))

    def do_step(self, t: float, h: float) -> None:
        status = self._do_step(self.fmu.component, t, h, 1)
        if status > 1:
            self.check_status(stepper.call_name(self.functions[1], t), status)

    def stop(self) -> None:
        """Terminate and free the instance (once); Ctrl-C waits until it is done."""
        with deferred_interrupt():
            self.alive = False
            self.slave.free()


class Master:
    """Fixed-step master over fmpy's FMU2Slave and FMU3Slave (:mod:`cosim.slave`;
    each FMU's version read from its model description, so one system may mix both).

    ``order`` None means Jacobi coupling; a sequence of instance names means
    Gauss-Seidel in that order (instances not named come after, in definition order).
    Use as a context manager, or call :meth:`close`: it terminates and frees the
    instances and removes the folders the FMUs were extracted into.
    """

    def __init__(self, components: Sequence[Component], connections: Iterable[Connection],
                 step: float, order: Sequence[str] | None = None,
                 extracted: dict | None = None):
        if not (math.isfinite(step) and step > 0.0):
            raise MasterError(f"communication step = {step!r} s must be a positive number")
        self.step = step
        self.components = list(components)
        self.connections = list(connections)
        self.order = None if order is None else list(order)
        self._tmp: scratch.Folder | None = None
        self._extracted = dict(extracted or {})
        self._instances: dict[str, _Instance] = {}
        self._descriptions = {}
        #: which loop stepped the last run (:mod:`cosim.stepper`): "c" or "python",
        #: and why (where the C library is, or why it was not used)
        self.step_loop: str | None = None
        self.step_loop_why: str | None = None
        names = [c.name for c in self.components]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise MasterError(f"instance names must be unique; repeated: {', '.join(sorted(dup))}")
        for c in self.components:
            key = str(Path(c.fmu).resolve())
            if key not in self._descriptions:
                if not Path(c.fmu).exists():
                    raise MasterError(f"instance '{c.name}': FMU file {c.fmu} not found")
                self._descriptions[key] = _read_description(c)
        self.check()

    # --- checks ---------------------------------------------------------------
    def description(self, instance: str):
        comp = next(c for c in self.components if c.name == instance)
        return self._descriptions[str(Path(comp.fmu).resolve())]

    def _variable(self, ref: str, what: str):
        inst, var = _split(ref, what)
        names = [c.name for c in self.components]
        if inst not in names:
            close = difflib.get_close_matches(inst, names, n=3)
            hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
            raise MasterError(f"{what} '{ref}': unknown instance '{inst}'{hint} "
                              f"(instances: {', '.join(names)})")
        variables = {v.name: v for v in self.description(inst).modelVariables}
        if var not in variables:
            close = difflib.get_close_matches(var, list(variables), n=3)
            hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
            raise MasterError(f"{what} '{ref}': instance '{inst}' has no variable '{var}'{hint}")
        return inst, variables[var]

    def check(self) -> None:
        """Raise MasterError for any ill-formed parameter or connection."""
        for c in self.components:
            variables = {v.name: v for v in self.description(c.name).modelVariables}
            for p in c.parameters:
                if p not in variables:
                    close = difflib.get_close_matches(p, list(variables), n=3)
                    hint = f"; did you mean {', '.join(repr(x) for x in close)}?" if close else ""
                    raise MasterError(f"parameter '{c.name}.{p}': no such variable{hint}")
                v = variables[p]
                if v.causality not in ("parameter", "input") or v.variability == "constant":
                    raise MasterError(f"'{c.name}.{p}' has causality {v.causality} and "
                                      f"variability {v.variability}: it cannot be set")
                if slave_mod.kind_of(v) is None:
                    raise MasterError(f"'{c.name}.{p}' has type {v.type}: only Real, "
                                      f"Integer, Boolean and String (FMI 3.0: Float64, "
                                      f"Int32, Boolean, String) parameters can be set")
        targets = {}
        for con in self.connections:
            _, src = self._variable(con.source, "connection source")
            _, dst = self._variable(con.target, "connection target")
            if src.causality != "output":
                raise MasterError(f"connection source '{con.source}' has causality "
                                  f"{src.causality}; it must be an output")
            if dst.causality != "input":
                raise MasterError(f"connection target '{con.target}' has causality "
                                  f"{dst.causality}; it must be an input")
            # FMI 2.0 Real and FMI 3.0 Float64 are one kind: a mixed system connects them
            kind = slave_mod.kind_of(src)
            if kind != slave_mod.kind_of(dst) or kind is None:
                problem = f"type {src.type} does not match {dst.type}"
            elif kind != slave_mod.FLOAT:
                problem = f"only Real (FMI 3.0: Float64) connections are supported, not {src.type}"
            elif _unit(src) != _unit(dst):
                problem = f"unit {_unit(src) or 'none'} does not match {_unit(dst) or 'none'}"
            else:
                problem = None
            if problem is not None:
                raise MasterError(f"connection '{con.source}' -> '{con.target}': {problem}")
            if con.target in targets:
                raise MasterError(f"input '{con.target}' is connected twice (from "
                                  f"'{targets[con.target]}' and '{con.source}')")
            targets[con.target] = con.source
        if self.order is not None:
            names = [c.name for c in self.components]
            for n in self.order:
                if n not in names:
                    raise MasterError(f"Gauss-Seidel order names unknown instance '{n}'")

    # --- life cycle -----------------------------------------------------------
    def _unzip(self, fmu: str | Path) -> str:
        key = str(Path(fmu).resolve())
        if key not in self._extracted:
            if self._tmp is None:   # rendezvous-fmus-<pid>-*: removed by a later run if killed
                self._tmp = scratch.Folder("rendezvous-fmus-")
            target = Path(self._tmp.path) / f"{len(self._extracted)}_{Path(fmu).stem}"
            self._extracted[key] = extract(str(fmu), unzipdir=str(target))
        return self._extracted[key]

    def start(self, start_time: float = 0.0) -> None:
        """Instantiate and initialise every instance (once), as FMI describes it: each
        instantiated with its parameters set in Initialization Mode, then the connected
        values passed on in the order of the FMUs' declared dependencies
        (:mod:`cosim.initialization`), then every instance out of Initialization Mode.
        A SIGINT noted meanwhile (:func:`cosim.interrupts.held`) is raised between two
        instances."""
        new = []
        for c in self.components:
            if c.name in self._instances:
                continue
            interrupts.check()
            cwd = os.getcwd()
            try:
                inst = _Instance(c, self.description(c.name), self._unzip(c.fmu))
            except Exception as exc:    # extraction, a missing or wrong binary
                raise FMUFileError(f"instance '{c.name}': cannot load FMU file {c.fmu}: "
                                   f"{_one_line(exc)}; {_FMU_FIX}") from None
            finally:
                # fmpy changes into the FMU's binary folder to load it and, when the load
                # fails, does not change back: that folder is ours and removed on close
                os.chdir(cwd)
            self._instances[c.name] = inst
            try:
                inst.start(start_time)
            except FMUFailure as exc:
                if exc.call != "instantiate":
                    raise
                # fmi2Instantiate refused: the FMU file is broken (say, a syntax error
                # in its script); its last error, first line, says why
                raise FMUFileError(f"instance '{c.name}': FMU file {c.fmu} does not "
                                   f"instantiate: {_first_error(exc.log)}; {_FMU_FIX}",
                                   exc.log) from None
            new.append(inst)
        if new:
            self._initialize(new)

    def initialization_plan(self) -> list:
        """The order in which the connected values are passed on in Initialization
        Mode (:func:`cosim.initialization.plan`), from the FMUs' declared
        dependencies."""
        deps = {c.name: initialization.dependencies_of(self.description(c.name))
                for c in self.components}
        return initialization.plan(self.connections, deps)

    def _initialize(self, entered: Sequence[_Instance]) -> None:
        """Pass the connected values on into the instances ``entered`` (in
        Initialization Mode), then take them out of it."""
        if not entered:
            return
        waiting = {inst.name for inst in entered}
        instances = self._instances

        def get(ref):
            inst, var = ref.split(".", 1)
            return instances[inst].get_real(var)

        def put(ref, value):
            inst, var = ref.split(".", 1)
            if inst in waiting:
                instances[inst].set_real(var, value)

        try:
            initialization.propagate(self.initialization_plan(), get, put)
        except initialization.InitializationError as exc:
            raise MasterError(str(exc)) from None
        for inst in entered:
            interrupts.check()
            inst.exit()

    def reset(self, parameters: dict | None = None) -> None:
        """Reset every instance (fmi2Reset) and initialise it again, optionally with
        new parameter values {instance: {name: value}}: reuses loaded instances."""
        for name, inst in self._instances.items():
            if parameters and name in parameters:
                inst.parameters.update(parameters[name])
            inst.restart(0.0)
        self._initialize(list(self._instances.values()))

    def close(self) -> None:
        """Free every instance and remove the extracted FMUs; Ctrl-C waits for it."""
        with deferred_interrupt():
            for inst in self._instances.values():
                inst.stop()
            self._instances.clear()
            if self._tmp is not None:
                self._tmp.remove()
                self._tmp = None

    def __enter__(self) -> "Master":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- stepping -------------------------------------------------------------
    def _plan(self, extra: Sequence[str] = ()) -> None:
        """Precompute value references: what to read from and write to each instance.

        Each instance's read list holds its Real outputs first, then its Integer and
        Boolean ones (read as floats); ``_read_index`` maps "inst.var" to the
        position of the value in that list."""
        reals: dict[str, list] = {}
        others: dict[str, list] = {}
        seen = set()
        for ref in [c.source for c in self.connections] + list(extra):
            if ref in seen:
                continue
            seen.add(ref)
            inst, v = self._variable(ref, "variable")
            kind = slave_mod.kind_of(v)
            if kind not in (slave_mod.FLOAT, slave_mod.INT, slave_mod.BOOL):
                raise MasterError(f"variable '{ref}' has type {v.type}: only Real, Integer "
                                  f"and Boolean (FMI 3.0: Float64, Int32, Boolean) outputs "
                                  f"can be read")
            (reals if kind == slave_mod.FLOAT else others).setdefault(inst, []).append(
                (ref, kind, v))
        self._reads = {}
        self._read_index = {}
        for inst in set(reals) | set(others):
            r = reals.get(inst, [])
            o = others.get(inst, [])
            ints = [x for x in o if x[1] == slave_mod.INT]
            bools = [x for x in o if x[1] == slave_mod.BOOL]
            self._reads[inst] = ([v.valueReference for _, _, v in r],
                                 [v.valueReference for _, _, v in ints],
                                 [v.valueReference for _, _, v in bools])
            for i, (ref, _, _) in enumerate(r + ints + bools):
                self._read_index[ref] = i
        #: instance -> (input value references, the source "instance.variable" per input)
        self._writes: dict[str, tuple[list[int], list[str]]] = {}
        for con in self.connections:
            inst, v = self._variable(con.target, "connection target")
            vrs, refs = self._writes.setdefault(inst, ([], []))
            vrs.append(v.valueReference)
            refs.append(con.source)
        names = [c.name for c in self.components]
        self._sequence = names if self.order is None else (
            self.order + [n for n in names if n not in self.order])
        for name, inst in self._instances.items():
            r, i, b = self._reads.get(name, ([], [], []))
            inst.prepare(r, i, b, self._writes.get(name, ([], []))[0])

    def _outputs(self) -> list[float]:
        """Every instance's read outputs in one flat list, as the instances give them
        now (in definition order, each one's values as its read() lists them); notes
        where each instance's values begin."""
        flat: list = []
        self._offsets = {}
        for c in self.components:
            self._offsets[c.name] = len(flat)
            flat.extend(self._instances[c.name].read())
        return flat

    def _at(self, ref: str) -> int:
        """The flat index of ``instance.variable``."""
        return self._offsets[ref.split(".", 1)[0]] + self._read_index[ref]

    def _step_loop(self, flat: list, record: Sequence[str], watch: tuple,
                   rows: list) -> stepper.StepLoop:
        """The run's step loop (:func:`cosim.stepper.choose`): the instances in
        stepping order, the inputs each sets, the recorded and the watched values, all
        as indices into ``flat``."""
        at = self._at
        instances = [(self._instances[name], self._offsets[name],
                      [at(ref) for ref in self._writes.get(name, ((), ()))[1]])
                     for name in self._sequence]
        return stepper.choose(instances, flat, self.order is not None,
                              [at(ref) for ref in record], watch,
                              [at(ref) for ref in watch], rows)

    def run(self, stop_time: float, record: Sequence[str] = (), record_every: int = 1,
            stop_condition: Callable[[float, dict], bool] | None = None,
            watch: Sequence[str] = (),
            progress: Callable[[float, dict], None] | None = None) -> MasterResult:
        """Step from 0 to ``stop_time`` (or until ``stop_condition(t, watched)`` is
        true).  ``record`` names ``instance.variable`` outputs to keep as time series;
        ``watch`` names those passed to ``stop_condition`` and ``progress`` (called
        about once per simulated second).  An FMU failure or Ctrl-C ends the run with
        what was recorded so far and ``error`` set.

        Ctrl-C ends the run wherever it lands: the run holds SIGINT back
        (:func:`cosim.interrupts.held`) and acts on it between two instances as they
        start and between two steps, so no FMU call is cut; an FMU that reports a
        KeyboardInterrupt of its own (its log says so) is an interruption too, not an
        FMU failure.  ``self.columns`` holds the series recorded so far also while the
        run is going."""
        record = list(dict.fromkeys(record))
        self._rows = rows = []          # (time, recorded values...) per recorded step
        self._row_names = ["time"] + record
        h = self.step
        state = RunState()
        failure = None
        interrupted = False
        loop = None
        wall0 = time.perf_counter()
        try:
            with interrupts.held():
                try:
                    # instantiate, set the parameters, initialise (once)
                    self.start()
                    # the value references each step sets and gets
                    self._plan(record + list(watch))
                    # the outputs after initialisation: the first row and inputs
                    loop = self._step_loop(self._outputs(), record, tuple(watch), rows)
                    self.step_loop, self.step_loop_why = loop.kind, loop.why
                    loop.snapshot(0.0)
                    # per step: set the inputs, fmi2DoStep, get the outputs
                    drive(state, h, step_count(stop_time, h), loop.advance, loop.watched,
                          loop.snapshot, record_every, stop_condition, progress)
                except FMUFailure as exc:
                    failure = exc
                    if interrupts.pending() or _interrupted_in_fmu(exc.log):
                        raise KeyboardInterrupt from None
                if interrupts.pending():    # noted during the last step: still Ctrl-C
                    raise KeyboardInterrupt
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if loop is not None:
                loop.close()
        interrupts.clear()      # acted on: this result says so
        columns = self.columns
        self._rows = None
        self.columns = columns
        if interrupted:
            where = f" (in {failure.instance}'s {failure.call})" if failure else ""
            error = interrupted_at(state, h, where)
            failure = None
        else:
            error = None if failure is None else str(failure)
        return MasterResult(columns, state.n, state.n * h, time.perf_counter() - wall0,
                            state.stopped, error, failure)

    @property
    def columns(self) -> dict:
        """The series of the last run, "time" and each recorded ``instance.variable``
        -> list of floats: while a run goes, those recorded so far (made from its rows
        when read); after it, the run's result."""
        rows = getattr(self, "_rows", None)
        if rows is None:
            return self.__dict__.get("_columns", {"time": []})
        k = len(rows)           # rows are appended whole: every one is complete
        series = list(zip(*rows[:k])) if k else [()] * len(self._row_names)
        return {name: list(values) for name, values in zip(self._row_names, series)}

    @columns.setter
    def columns(self, value: dict) -> None:
        self.__dict__["_columns"] = value
