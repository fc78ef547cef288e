"""Shared co-simulation boilerplate for the project's pythonfmu FMUs, FMI 2.0 and 3.0.

Every FMU script of the project (aircraft, wind field, flight plan, guidance)
subclasses :class:`FmuSlaveBase` and only describes its variables and how to
build and advance its plain-Python model: that one declaration is built as the
FMU's FMI 2.0 and FMI 3.0 builds (``fmus.build``; the FMI 3.0 model description is
derived from the FMI 2.0 one, ``fmus.fmi3_description``), and the same slave runs
behind both binaries.  This module takes care of the rest:

* variable registration with a description and an SI unit (and optional
  min/max) for every variable, written into the model description;
* parameter validation: declared ranges are checked at
  ``fmi2ExitInitializationMode`` and every violation is logged through the FMI
  logger naming the variable, its value and the allowed range;
* detection of non-finite inputs and outputs;
* FMU state get/set/serialize covering the registered variables *and* the
  internal state of the plain model (through its ``get_state``/``set_state``);
* ``fmi2Reset`` (the pythonfmu wrapper re-creates the Python object, so the
  constructor must fully define the initial state, which it does here).

Error handling: FMI statuses from Python
----------------------------------------
The FMUs run in the project's own binary (a C wrapper and the Python bridge
``rendezvous_fmi_bridge``), which keeps pythonfmu's Python API and maps what a
slave method does to an FMI status:

* a method returns normally: ``fmi2OK``; ``do_step`` returning False:
  ``fmi2Discard``;
* a method raises :class:`FmuError` (any exception with an integer
  ``fmi_status``): that status, ``fmi2Error`` for :class:`FmuError`, with the
  exception's message logged by the bridge (so the slave logs nothing more);
* any other exception: ``fmi2Error`` with the traceback logged;
* ``KeyboardInterrupt``: ``fmi2Error``, and the interrupt is raised again in
  the host's main thread.

An ``fmi2Error`` from this base always means "this call failed and changed
nothing": every method validates everything before it applies anything.

* invalid parameters: logged at exitInitializationMode; the instance is then
  *invalid*: outputs keep their (finite) start values and every doStep logs
  the problem again and returns discard (fmi2Reset to start again);
* a rejected step returns discard, with state, outputs and clock left at the
  last good values, so the importer may fix the cause and retry from the same
  time: a non-finite or out-of-range input, a step size that is not finite
  and > 0 or above the FMU's :attr:`FmuSlaveBase.max_step_size`, a
  currentCommunicationPoint that does not continue the instance's own clock
  (see :data:`TIME_TOLERANCE`), a model error (``ValueError``) or any other
  exception during the step (logged as an internal error);
* ``KeyboardInterrupt`` inside a step: the model state saved before the step
  is restored (lazily, at the instance's next use, so that Ctrl-C returns at
  once even from a 6-DOF model whose restore replays the run) and the
  interrupt propagates;
* calls that are errors by FMI 2.0 (set on an output, a fixed parameter after
  initialization, an unknown value reference, a type mismatch, a String
  access, a non-finite startTime): :class:`FmuError`, nothing set;
* FMU states: getFMUstate/serialize failures, bytes that are not a state of
  this FMU, and a state that does not pass the whole validation of
  :meth:`FmuSlaveBase._set_fmu_state` raise :class:`FmuError`; the instance is
  left exactly as it was.

Outputs are never NaN: they only change when all newly computed values are
finite.  (Under pythonfmu 0.7's own binary, which this replaces, any exception
became ``fmi2Fatal`` and left dangling pointers behind; that is why the base
used to log and ignore such calls.)

One doStep, call by call
------------------------
Every doStep takes one route, the same for both FMI versions and every slave
(docs/fmu-binary.md, "One doStep"): ``fmi2DoStep`` / ``fmi3DoStep``
(``fmus/native/fmi2_python.c``, ``fmi3_python.c``) -> ``bi_do_step``
(``fmus/native/bridge_instance.c``: the Real inputs the binary holds, the one
crossing into Python) -> the bridge's ``step`` (the inputs stored, the life cycle)
-> :meth:`FmuSlaveBase.step`, which makes every other check of doStep, once, and
writes its message (the step plan's generated ``first_failure`` says which check
failed, if one did), then steps: the undo saved, the script's ``advance``, the
outputs checked and stored (the plan's ``store_outputs``), the clock moved; the
outputs go back as one tuple, which the binary copies into its buffer.  A slave
driven in Python (pythonfmu's ``do_step``) takes the same :meth:`FmuSlaveBase.step`.

Writing an FMU script
---------------------
::

    # fmus/scripts/<unique_name>_fmu.py  (the file name is the module name in the host)
    from rendezvous_fmu_base import FmuSlaveBase, ParameterError
    from my_package import MyModel            # bundled through FmuSpec.packages

    class MySlave(FmuSlaveBase):
        model_name = "MyModel"                 # == FmuSpec.name == .fmu file stem
        model_description = "What it does"

        def define_variables(self):
            self.add_parameter("gain", 1.0, "1", "Gain", min=0.0, min_open=True)
            self.add_input("x", 0.0, "m", "Input position")
            self.add_output("y", "m", "Output position")

        def create_model(self, params, inputs):
            return MyModel(gain=params["gain"])

        def initial_outputs(self, model, start_time, inputs):
            return {"y": model.output(inputs["x"])}

        def advance(self, model, t, h, inputs):
            model.step(inputs["x"], h)
            return {"y": model.y}      # outputs at t + h

Then add a line for it to :data:`fmus.build.FMU_SPECS` (the packages to bundle)
and build with ``rendezvous build``.

This module must stay importable with only the standard library and
pythonfmu, and must not import any other project module: the build copies it
into each FMU's ``resources/`` folder under its own name, the top-level module
``rendezvous_fmu_base`` (see :mod:`fmus.build`), beside the script, as it sits
beside the scripts in ``fmus/scripts/``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import sys
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

__all__ = [
    "FmuError",
    "FmuSlaveBase",
    "ParameterError",
    "STATE_FORMAT",
    "TIME_TOLERANCE",
    "format_value",
]

#: Version tag stored in every FMU state.
STATE_FORMAT = "rendezvous-fmu-state-1"

#: Relative tolerance of the check that doStep's currentCommunicationPoint
#: continues the instance's own clock (the end of the last successful step, the
#: restored state's time, or the start time): |t - clock| <= TIME_TOLERANCE *
#: max(1, |clock|), and never half a step or more.  The instance's clock is the
#: master's own previous t + h, so the only mismatch a correct master produces
#: is rounding: t = t0 + n*h (cosim.master, fmpy) against (t0 + (n-1)*h) + h
#: differed by at most 1.14e-14 * max(1, |t|) over 10 step sizes (1/160 s to
#: 1/3 s), 4 start times and up to 2e6 steps; a master with t += h gives no
#: mismatch at all.  1e-9 is five orders of magnitude above that and, at the
#: 2,000 s of a long run, 2 us: far below any step size.
TIME_TOLERANCE = 1e-9


def _time_tolerance(clock: float, h: float) -> float:
    """How far doStep's time may lie from the instance's ``clock`` for a step of size
    ``h``: TIME_TOLERANCE * max(1, |clock|), and at most h / 2."""
    tol = TIME_TOLERANCE * (clock if clock > 1.0 else -clock if clock < -1.0 else 1.0)
    return 0.5 * h if 0.5 * h < tol else tol


# Life-cycle modes of an instance.
_INSTANTIATED = "instantiated"
_INITIALIZATION = "initialization"
_STEP = "step"
_INVALID = "invalid"  # exitInitializationMode found bad parameters
_TERMINATED = "terminated"
_BROKEN = "broken"    # the model could not be restored after a failed step
_MODES = (_INSTANTIATED, _INITIALIZATION, _STEP, _INVALID, _TERMINATED)  # valid in a state


class FmuError(Exception):
    """An FMI call failed and changed nothing.

    Raised from a slave method, the project's FMU binary returns
    :attr:`fmi_status` (``fmi2Error``) and logs the message (category
    logStatusError), so the message must say everything: what was wrong, the
    value and what is allowed."""

    #: fmi2Error
    fmi_status = 3


class ParameterError(ValueError):
    """A parameter (or a combination of parameters) is out of range.

    ``name`` is the FMU variable name, ``value`` its value and ``allowed`` a
    human-readable description of the allowed range, e.g. ``"> 0 rad/s"``.
    """

    def __init__(self, name: str, value: Any, allowed: str, unit: str = "") -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        unit_txt = f" {unit}" if unit and unit != "1" else ""
        super().__init__(
            f"parameter {name} = {format_value(value)}{unit_txt} is out of range; "
            f"allowed range is {allowed}"
        )


def format_value(value: Any) -> str:
    """Render a value for a log message (floats with full precision)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _num(x: float) -> str:
    """Short rendering of a bound (12 significant digits)."""
    return f"{x:.12g}"


@dataclasses.dataclass(slots=True, eq=False)
class _Meta:
    """Registration data of one variable (beyond what pythonfmu keeps)."""

    name: str
    kind: str                   # "real" | "integer" | "boolean"
    causality: str              # "parameter" | "input" | "output"
    unit: Optional[str]
    min: Optional[float]
    max: Optional[float]
    min_open: bool
    max_open: bool
    description: str
    start: Any
    vr: Optional[int] = None
    depends: Optional[tuple] = None     # outputs: the inputs the start-time value depends on

    def allowed_text(self) -> str:
        unit = f" {self.unit}" if self.unit and self.unit != "1" else ""
        parts = []
        if self.min is not None and self.max is not None and not self.min_open and not self.max_open:
            return f"[{_num(self.min)}, {_num(self.max)}]{unit}"
        if self.min is not None:
            parts.append(f"{'>' if self.min_open else '>='} {_num(self.min)}{unit}")
        if self.max is not None:
            parts.append(f"{'<' if self.max_open else '<='} {_num(self.max)}{unit}")
        if not parts:
            return "any finite value" if self.kind == "real" else "any value"
        return " and ".join(parts)

    def check(self, value) -> Optional[str]:
        """None if ``value`` is allowed, else the reason."""
        if self.kind == "real":
            if not math.isfinite(value):
                return f"is not finite; allowed range is {self.allowed_text()}"
        if self.min is not None and (value <= self.min if self.min_open else value < self.min):
            return f"is out of range; allowed range is {self.allowed_text()}"
        if self.max is not None and (value >= self.max if self.max_open else value > self.max):
            return f"is out of range; allowed range is {self.allowed_text()}"
        return None


class _Declared:
    """A pythonfmu variable that also writes into its type element (``Real`` or
    ``Integer``) what its :class:`_Meta` declares beyond pythonfmu: a Real's unit,
    closed bounds and exact start value, an Integer's bounds."""

    def __init__(self, name, meta: _Meta, **kwargs):
        super().__init__(name, **kwargs)
        self._meta = meta

    def to_xml(self):
        node = super().to_xml()
        elem = node.find(self._type_element)
        if elem is not None:
            meta = self._meta
            if meta.kind == "real":
                # closed bounds only: an open one cannot be said in the description
                lo = None if meta.min is None or meta.min_open else repr(float(meta.min))
                hi = None if meta.max is None or meta.max_open else repr(float(meta.max))
            else:
                # an open bound is the nearest integer inside it
                lo = None if meta.min is None else str(int(meta.min) + (1 if meta.min_open else 0))
                hi = None if meta.max is None else str(int(meta.max) - (1 if meta.max_open else 0))
            for key, value in (("unit", meta.unit or None), ("min", lo), ("max", hi)):
                if value is not None:
                    elem.set(key, value)
            if meta.kind == "real" and "start" in elem.attrib and self.start is not None:
                # 16 significant digits (pythonfmu's default) do not always
                # round-trip a double; repr does.
                elem.set("start", repr(float(self.start)))
        return node


class _RealVar(_Declared, Real):
    _type_element = "Real"


class _IntegerVar(_Declared, Integer):
    _type_element = "Integer"


#: What :meth:`_StepPlan.first_failure` returns: no check failed, or which one did.
_PASSED, _BAD_STEP_SIZE, _BAD_TIME, _ABOVE_MAX_STEP, _BAD_INPUT = range(5)


class _StepPlan:
    """doStep's checks and what a step reads and writes, made once per instance from
    the registered variables (registered in the constructor only) as straight-line
    code, here and nowhere else (see below).

    ``first_failure(inputs, t, h, clock)`` makes the checks of :meth:`FmuSlaveBase.step`
    after the mode, in its order, on the time ``t``, the step size ``h``, the
    instance's clock and ``inputs`` (the dict of every input): the first that fails
    (``_BAD_STEP_SIZE``: ``h`` not finite and > 0 or ``t`` not finite;
    ``_BAD_TIME``: ``t`` does not continue ``clock`` within :data:`TIME_TOLERANCE`;
    ``_ABOVE_MAX_STEP``; ``_BAD_INPUT``: the unbounded Real inputs have no finite sum,
    or a bounded one is not finite or not within its bounds, compared as
    :meth:`_Meta.check` compares), or ``_PASSED``; :meth:`FmuSlaveBase.step` writes
    the message of the check that failed.  ``read_inputs(values)`` is the dict of
    the inputs read from ``values``.  ``store_outputs(outs, values)`` converts the
    outputs a step returned and stores them into ``values`` (only when all of them
    convert and the Real ones are finite) and returns them as a tuple in the order
    of the binary's buffer (the Real outputs, then the Integer ones;
    :meth:`FmuSlaveBase.value_buffer`), or None with nothing stored (the caller's
    checked loop then says what is wrong); ``buffered_outputs(values)`` is that
    tuple read from ``values``.

    Why code generated as text, here and nowhere else: the checks and the
    conversions run on every step of every instance, and Python's cost is per
    bytecode.  Written with Python's functions in C for it instead
    (``operator.itemgetter``, ``map``, ``zip``, ``sum``, ``dict.update``), the step
    plan made a Fig. 2 step through the six FMUs cost 396,562 instructions instead of
    341,128 (``tools/callgrind_fig2.py``, the same route otherwise): for the few
    variables of an FMU the iterators cost more than a line per variable."""

    __slots__ = ("first_failure", "read_inputs", "store_outputs", "buffered_outputs",
                 "partial")

    def __init__(self, slave: "FmuSlaveBase") -> None:
        meta = slave._meta
        names = tuple(slave._input_names)
        real_in = [n for n in names if meta[n].kind == "real"]
        #: an input that is not Real: the binary's dict (Real inputs only) is not all
        self.partial = len(real_in) < len(names)
        # total: the sum of the Real inputs, finite if and only if each is (or finite
        # ones overflow it: the message's loop then finds nothing wrong and the step
        # goes on); the bounds are the registered objects, compared as _Meta.check
        # compares them
        bounded = [meta[n] for n in real_in if meta[n].min is not None or meta[n].max is not None]
        var = {m.name: f"v{k}" for k, m in enumerate(bounded)}
        namespace: Dict[str, Any] = {"TIME_TOLERANCE": TIME_TOLERANCE, "INF": math.inf,
                                     "time_tolerance": _time_tolerance,
                                     "TWICE_TOLERANCE": 2.0 * TIME_TOLERANCE,
                                     "MAX_STEP": slave.max_step_size}
        ok = ["total - total == 0.0"]
        for k, m in enumerate(bounded):
            if m.min is not None:
                namespace[f"lo{k}"] = m.min
                ok.append(f"v{k} {'>' if m.min_open else '>='} lo{k}")
            if m.max is not None:
                namespace[f"hi{k}"] = m.max
                ok.append(f"v{k} {'<' if m.max_open else '<='} hi{k}")
        top = "MAX_STEP" if slave.max_step_size is not None else "INF"
        less = "<=" if slave.max_step_size is not None else "<"
        src = ["def first_failure(inputs, t, h, clock):",
               # at once when t continues the clock within the smallest tolerance there
               # can be and h is at least twice that (a master's t = n h differs from
               # the clock's (n - 1) h + h on most steps, by far less): every check of
               # t and h passed; else each, in order
               f"    if not (-TIME_TOLERANCE <= t - clock <= TIME_TOLERANCE and "
               f"TWICE_TOLERANCE <= h {less} {top}):",
               "        if not (t - t == 0.0 and 0.0 < h < INF):",
               f"            return {_BAD_STEP_SIZE}",
               "        if t != clock:",
               "            tol = time_tolerance(clock, h)",
               "            if not -tol <= t - clock <= tol:",
               f"                return {_BAD_TIME}"]
        if slave.max_step_size is not None:
            src += ["        if h > MAX_STEP:", f"            return {_ABOVE_MAX_STEP}"]
        if not real_in:
            src.append("    total = 0.0")
        elif self.partial or len(real_in) <= 4:     # (the fewer bytecodes)
            src.append("    total = " + " + ".join(f"inputs[{n!r}]" for n in real_in))
        else:                   # inputs holds them all, and only them
            src.append("    total = sum(inputs.values())")
        src += [f"    {var[m.name]} = inputs[{m.name!r}]" for m in bounded]
        src += [f"    if not ({' and '.join(ok)}):", f"        return {_BAD_INPUT}",
                f"    return {_PASSED}"]
        src.append("def read_inputs(values):")
        src.append("    return {" + ", ".join(f"{n!r}: values[{n!r}]" for n in names) + "}")
        reals = [n for n in slave._output_names if meta[n].kind == "real"]
        others = [n for n in slave._output_names if meta[n].kind != "real"]
        ints = [n for n in others if meta[n].kind == "integer"]
        out = {n: f"r{i}" for i, n in enumerate(reals)}
        conv = {n: f"c{i}" for i, n in enumerate(others)}
        # store_outputs: every conversion before the first store (a failing one leaves
        # values as they were); the tuple in value_buffer's order
        src.append("def store_outputs(outs, values):")
        src += [f"    {out[n]} = float(outs[{n!r}])" for n in reals]
        src.append(f"    total = {' + '.join(out.values()) or '0.0'}")
        src.append("    if total - total != 0.0:")
        src.append("        return None")
        src += [f"    {conv[n]} = {'int' if meta[n].kind == 'integer' else 'bool'}(outs[{n!r}])"
                for n in others]
        src += [f"    values[{n!r}] = {out[n]}" for n in reals]
        src += [f"    values[{n!r}] = {conv[n]}" for n in others]
        src.append("    return (" + "".join(f"{v}, " for v in
                                          [out[n] for n in reals] + [conv[n] for n in ints])
                   + ")")
        src.append("def buffered_outputs(values):")
        src.append("    return (" + "".join(f"values[{n!r}], " for n in reals + ints) + ")")
        exec("\n".join(src) + "\n", namespace)  # noqa: S102 - built from variable names
        self.first_failure = namespace["first_failure"]
        self.read_inputs = namespace["read_inputs"]
        self.store_outputs = namespace["store_outputs"]
        self.buffered_outputs = namespace["buffered_outputs"]


class FmuSlaveBase(Fmi2Slave):
    """Base class of the project's co-simulation slaves.

    Subclasses set the class attributes ``model_name`` (the FMU's model
    identifier and file name), ``model_description`` (one sentence) and
    override:

    ``define_variables(self)``
        Register variables with :meth:`add_parameter`, :meth:`add_input`,
        :meth:`add_output` (and the integer/boolean variants).
    ``create_model(self, params, inputs)``
        Build the plain model from the parameter values (a dict name ->
        value; declared ranges are already checked) and the input values at
        initialization.  Raise :class:`ParameterError` for a bad combination
        (``ValueError`` is also caught and logged).
    ``initial_outputs(self, model, start_time, inputs)``
        Mapping of output values at the start time, for the inputs given (it must not
        change the model: it is also called in Initialization Mode, whenever a get
        follows a set, and the model it is given may then be the one the instance
        steps).  Each output declares (``depends_on`` of :meth:`add_output`) which
        inputs its start-time value depends on; the model description says so.
    ``advance(self, model, t, h, inputs)``
        Advance the model from ``t`` to ``t + h`` with the given inputs and
        return the outputs at ``t + h``.  Raise ``ValueError`` to reject the
        step; the base then restores the model state saved before the step.
        ``inputs`` (input name -> value) is for this step only: the FMU binary
        writes every step's values into the same dict, so read it, do not keep
        or change it.

    and optionally ``get_model_state``/``set_model_state`` (by default the
    model's own ``get_state``/``set_state`` are used if present; a model
    without them is treated as stateless; ``set_model_state`` must raise
    ``ValueError`` for a state it does not accept) and ``state_outputs`` (the
    outputs a model state implies, checked to be finite when a state is
    restored; by default the model's own ``outputs()`` if it has one).

    Before every step the base saves what it needs to undo the step if it is
    rejected: the model's own ``snapshot()`` (restored with its ``restore()``) if the
    model has both, a cheap exact copy of its state, else ``get_model_state``.

    A model that substeps sets :attr:`max_step_size`.
    """

    #: FMU model identifier (also the .fmu file name); defaults to the class name.
    model_name: Optional[str] = None
    #: One-line description of the FMU.
    model_description: Optional[str] = None
    author = "rendezvous-fmi"
    license = "MIT"
    #: Largest communication step size accepted, s (None = no bound).  Set it
    #: where the cost of a step grows with its size (a model that substeps):
    #: a larger step is rejected (discard) with a message naming the bound.
    max_step_size: Optional[float] = None

    # ------------------------------------------------------------------ setup
    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        if self.model_name:
            self.modelName = self.model_name
        if self.model_description:
            self.description = self.model_description
        self._values: Dict[str, Any] = {}
        self._meta: Dict[str, _Meta] = {}
        self._by_vr: Dict[int, _Meta] = {}
        self._real_names: Dict[int, str] = {}
        self._real_inputs: Dict[int, str] = {}
        self._param_names: List[str] = []
        self._input_names: List[str] = []
        self._output_names: List[str] = []
        self._mode = _INSTANTIATED
        self._start_time = 0.0
        self._time = 0.0
        self._model = None
        self._model_params: Optional[Dict[str, Any]] = None
        self._config_errors: List[str] = []
        # model state to restore before the model is used again (set when a
        # step was interrupted, see step); None = the model is up to date
        self._pending_restore: Optional[list] = None
        self._step_plan: Optional[_StepPlan] = None   # made at the first use
        self._saver: Optional[tuple] = None   # (model, take, restore): _step_saver
        self._buffered: tuple = ()  # value_buffer's names, in its order
        # the FMU binary's life-cycle check of doStep, set by its bridge: called when a
        # doStep finds the instance outside step mode, an FMI status if the call is
        # not allowed in the host's life-cycle state (logged there), else None
        self.step_refused: Optional[Callable[[], Optional[int]]] = None
        # Initialization Mode as FMI defines it (_refresh): until exitInitializationMode
        # the outputs follow the parameters and inputs (_follow); a set marks them
        # stale, a get (or the exit) computes them.
        self._follow = True
        self._stale = False
        # (params, inputs, model, outputs) of the last start-time computation
        self._initial: Optional[tuple] = None
        self.define_variables()

    # subclass hooks -----------------------------------------------------------
    def define_variables(self) -> None:  # pragma: no cover - overridden
        pass

    def create_model(self, params: Dict[str, Any], inputs: Dict[str, Any]):  # pragma: no cover
        return None

    def initial_outputs(self, model, start_time: float, inputs: Dict[str, Any]) -> Mapping[str, Any]:  # pragma: no cover
        return {}

    def advance(self, model, t: float, h: float, inputs: Dict[str, Any]) -> Mapping[str, Any]:  # pragma: no cover
        return {}

    def get_model_state(self, model) -> Any:
        getter = getattr(model, "get_state", None)
        return getter() if getter is not None else None

    def set_model_state(self, model, state: Any) -> None:
        if state is None:
            return
        model.set_state(state)

    def state_outputs(self, model) -> Optional[Mapping[str, Any]]:
        """Outputs implied by the model's current state (checked to be finite
        when an FMU state is restored), or None if the model does not say."""
        outputs = getattr(model, "outputs", None)
        return outputs() if callable(outputs) else None

    def _step_saver(self, model):
        """``(model, take, restore)``: the undo of one step of ``model``, found once per
        model object (kept in ``_saver``): ``take()`` (None: nothing to take) gives what
        ``restore(model, saved)`` puts back.  The model's own ``snapshot()``/``restore()`` when it has
        both (taken before every step, so they should be cheap and exact), else
        :meth:`get_model_state`/:meth:`set_model_state`."""
        snapshot = getattr(model, "snapshot", None)
        if snapshot is not None and getattr(model, "restore", None) is not None:
            take, restore = snapshot, _restore_snapshot
        else:
            if type(self).get_model_state is FmuSlaveBase.get_model_state:
                take = getattr(model, "get_state", None)
            else:
                take = functools.partial(self.get_model_state, model)
            restore = self.set_model_state
        self._saver = (model, take, restore)
        return self._saver

    def do_step(self, current_time: float, step_size: float) -> bool:
        """pythonfmu's doStep: :meth:`step`, True if the step was taken."""
        return self.step(current_time, step_size) is not None

    def step_failed(self, current_time: float, exc: Exception) -> None:
        """Log an exception that escaped a step (a bug, not a misuse): the step is
        rejected."""
        self._error(f"internal error in doStep at t = {format_value(current_time)} s: "
                    f"{type(exc).__name__}: {exc}; step rejected")

    # registration -------------------------------------------------------------
    def _register(self, name, kind, causality, unit, description, start, lo=None, hi=None,
                  lo_open=False, hi_open=False):
        if name in self._meta:
            raise ValueError(f"variable {name} registered twice")
        # interned: the step plan's generated code looks each variable up by this name
        # (an interned string is found without comparing its characters)
        name = sys.intern(name)
        if not description:
            raise ValueError(f"variable {name} needs a description")
        if kind == "real" and not unit:
            raise ValueError(f"Real variable {name} needs a unit (use '1' for dimensionless)")
        if kind == "real":
            start = float(start)
        elif kind == "integer":
            start = int(start)
        else:
            start = bool(start)
        meta = _Meta(name, kind, causality, unit, lo, hi, lo_open, hi_open, description, start)
        self._values[name] = start
        getter = (lambda n=name: self._values[n])
        fmi_causality = {
            "parameter": Fmi2Causality.parameter,
            "input": Fmi2Causality.input,
            "output": Fmi2Causality.output,
        }[causality]
        if causality == "parameter":
            variability = Fmi2Variability.fixed
            initial = Fmi2Initial.exact
        elif kind == "real":
            variability = Fmi2Variability.continuous
            initial = None
        else:
            variability = Fmi2Variability.discrete
            initial = None
        common = dict(causality=fmi_causality, description=description, variability=variability,
                      initial=initial, getter=getter, setter=None)
        if kind == "real":
            var = _RealVar(name, meta, **common)
        elif kind == "integer":
            var = _IntegerVar(name, meta, **common)
        else:
            var = Boolean(name, **common)
        self.register_variable(var, nested=False)
        meta.vr = var.value_reference
        if kind == "real":
            self._real_names[meta.vr] = name
            if causality == "input":
                self._real_inputs[meta.vr] = name
        self._meta[name] = meta
        self._by_vr[meta.vr] = meta
        {"parameter": self._param_names, "input": self._input_names,
         "output": self._output_names}[causality].append(name)
        return name

    def add_parameter(self, name: str, start: float, unit: str, description: str, *,
                      min: Optional[float] = None, max: Optional[float] = None,
                      min_open: bool = False, max_open: bool = False) -> str:
        """Real parameter (fixed).  ``min``/``max`` are checked at initialization;
        ``min_open``/``max_open`` make a bound exclusive (e.g. ``> 0``)."""
        return self._register(name, "real", "parameter", unit, description, start, min, max,
                              min_open, max_open)

    def add_integer_parameter(self, name: str, start: int, description: str, *,
                              min: Optional[int] = None, max: Optional[int] = None) -> str:
        """Integer parameter (fixed) with an inclusive range."""
        return self._register(name, "integer", "parameter", None, description, start, min, max)

    def add_input(self, name: str, start: float, unit: str, description: str, *,
                  min: Optional[float] = None, max: Optional[float] = None,
                  min_open: bool = False, max_open: bool = False) -> str:
        """Real continuous input; must be finite (and within min/max if given)
        at every doStep."""
        return self._register(name, "real", "input", unit, description, start, min, max,
                              min_open, max_open)

    def add_output(self, name: str, unit: str, description: str, start: float = 0.0,
                   depends_on: Optional[Iterable[str]] = None) -> str:
        """Real continuous output (initial = calculated).  ``start`` is only the
        value reported before Initialization Mode or while the parameters or the
        inputs cannot be initialized from (and by an invalid instance).
        ``depends_on``: the inputs the output's value at the start time depends on
        (None: every input); written into the model description's InitialUnknowns."""
        return self._output(self._register(name, "real", "output", unit, description, start),
                            depends_on)

    def add_integer_output(self, name: str, description: str, start: int = 0,
                           depends_on: Optional[Iterable[str]] = None, *,
                           min: Optional[int] = None, max: Optional[int] = None) -> str:
        """Integer discrete output, within the inclusive range ``min``/``max`` if given
        (written into the model description; a restored FMU state outside it is
        refused)."""
        return self._output(self._register(name, "integer", "output", None, description,
                                           start, min, max), depends_on)

    def _output(self, name: str, depends_on) -> str:
        if depends_on is not None:
            depends_on = tuple(depends_on)
            unknown = [n for n in depends_on
                       if n not in self._meta or self._meta[n].causality != "input"]
            if unknown:
                raise ValueError(f"output {name} depends on {', '.join(unknown)}, which "
                                 f"is not an input registered before it")
        self._meta[name].depends = depends_on
        return name

    def initial_dependencies(self) -> Dict[str, tuple]:
        """Output name -> the inputs its value at the start time depends on (in
        Initialization Mode), as registered.  After exitInitializationMode no output
        depends on an input set at a communication point: the outputs of doStep(t, h)
        are those at t + h, computed from the inputs set for t."""
        every = tuple(self._input_names)
        return {n: every if self._meta[n].depends is None else self._meta[n].depends
                for n in self._output_names}

    def to_xml(self, model_options: Dict[str, str] = dict()):  # noqa: B006 - pythonfmu's
        """pythonfmu's model description with the declared dependencies: under
        ``Outputs`` none (``dependencies=""``: an output after a step does not depend
        on an input set at that communication point), under ``InitialUnknowns`` the
        registered ones (:meth:`initial_dependencies`) and the parameters (knowns in
        Initialization Mode, as FMI 2.0 counts them)."""
        from xml.etree.ElementTree import SubElement

        root = super().to_xml(model_options)
        index = {v.name: i for i, v in enumerate(self.vars.values(), start=1)}
        for old in root.findall("ModelStructure"):
            root.remove(old)
        structure = SubElement(root, "ModelStructure")
        if self._output_names:
            outputs = SubElement(structure, "Outputs")
            for name in self._output_names:
                SubElement(outputs, "Unknown", index=str(index[name]), dependencies="")
            initial = SubElement(structure, "InitialUnknowns")
            params = [index[n] for n in self._param_names]
            for name, inputs in self.initial_dependencies().items():
                known = sorted(params + [index[n] for n in inputs])
                SubElement(initial, "Unknown", index=str(index[name]),
                           dependencies=" ".join(map(str, known)))
        return root

    # helpers available to subclasses -------------------------------------------
    @property
    def model(self):
        """The plain model (None before a successful initialization)."""
        self._settle()
        return self._model

    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok, category: Optional[str] = None, debug=None):
        """Queue a message for the FMI logger.

        FMI treats the message as a printf format string, so '%' is escaped.
        Never raises.
        """
        try:
            super().log(str(msg).replace("%", "%%"), status, category)
        except Exception:  # pragma: no cover - defensive
            pass

    def _error(self, msg: str) -> None:
        self.log(f"[{self.instance_name}] {msg}", Fmi2Status.error)

    #: The FMI version's function prefix in messages (the FMI 3.0 bridge sets "fmi3").
    fmi_prefix = "fmi2"

    def _fmi(self, call: str) -> str:
        """The name of the FMI function ``call`` (FMI 2.0's spelling) of this instance's
        FMI version, for messages."""
        return self.fmi_prefix + (call if self.fmi_prefix == "fmi2"
                                  else call.replace("FMUstate", "FMUState"))

    # life cycle -----------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        try:
            t0 = float(start_time)
        except (TypeError, ValueError):
            t0 = None
        if t0 is None or not math.isfinite(t0):
            raise FmuError(f"startTime = {format_value(start_time)} s is not a finite number; "
                           f"allowed range is any finite value; start time unchanged "
                           f"({self._start_time!r} s)")
        self._start_time = t0
        self._time = t0

    def enter_initialization_mode(self):
        try:
            if self._mode == _INSTANTIATED:
                self._mode = _INITIALIZATION
                self._stale = True
        except Exception as exc:  # pragma: no cover - defensive
            self._error(f"enterInitializationMode failed: {type(exc).__name__}: {exc}")

    def exit_initialization_mode(self):
        try:
            self._initialize()
        except Exception as exc:
            self._config_errors = [f"internal error during initialization: {type(exc).__name__}: {exc}"]
            self._mode = _INVALID
            self._model = None
            self._error(self._config_errors[0])

    def terminate(self):
        try:
            self._mode = _TERMINATED
        except Exception:  # pragma: no cover - defensive
            pass

    def _params(self) -> Dict[str, Any]:
        return {n: self._values[n] for n in self._param_names}

    def _inputs(self) -> Dict[str, Any]:
        return {n: self._values[n] for n in self._input_names}

    def _check_parameters(self) -> List[str]:
        errors = []
        for name in self._param_names:
            meta = self._meta[name]
            v = self._values[name]
            reason = meta.check(v)
            if reason is not None:
                unit = f" {meta.unit}" if meta.unit and meta.unit != "1" and math.isfinite(v) else ""
                errors.append(f"parameter {name} = {format_value(v)}{unit} {reason}")
        return errors

    def _start_values(self, params: Dict[str, Any], inputs: Dict[str, Any]):
        """(model, outputs, problems) at the start time for ``params`` and ``inputs``:
        the model :meth:`create_model` makes and the converted outputs
        :meth:`initial_outputs` gives, or None, None and what is wrong.  Changes
        nothing of the instance."""
        errors = self._check_parameters()
        # Inputs need only be finite here: an importer may pass on outputs that are
        # not computed yet (Ecos transfers every connection before its sources
        # initialise, e.g. an airspeed of 0), so declared input ranges are checked
        # at every doStep, where the values are the ones the step uses.
        for name, v in inputs.items():
            if self._meta[name].kind == "real" and not math.isfinite(v):
                errors.append(f"input {name} = {format_value(v)} {self._meta[name].check(v)}")
        if errors:
            return None, None, errors
        try:
            model = self.create_model(dict(params), dict(inputs))
        except ValueError as exc:
            return None, None, [str(exc)]
        try:
            outs = dict(self.initial_outputs(model, self._start_time, dict(inputs)))
        except ValueError as exc:
            return None, None, [f"initial outputs: {exc}"]
        converted, problems = self._convert_outputs(outs)
        if problems:
            return None, None, problems
        return model, converted, []

    def _start_values_cached(self, params, inputs):
        """:meth:`_start_values`, reusing the last computation when the parameters and
        the inputs are the same (a get in Initialization Mode, then the exit, make one
        model, not two)."""
        cached = self._initial
        if cached is not None and cached[0] == params and cached[1] == inputs:
            return cached[2], cached[3], []
        model, outputs, problems = self._start_values(params, inputs)
        self._initial = None if model is None else (params, inputs, model, outputs)
        return model, outputs, problems

    def _refresh(self) -> None:
        """Outputs on demand: in Initialization Mode, after a set marked them stale, the
        outputs exitInitializationMode would give for the current parameters and inputs
        (the start values while those cannot be initialized from; the exit then says
        why).  After the exit the outputs change with the steps only: an input set at
        a communication point is used by the next step (the model description's
        ``Outputs`` have no dependencies)."""
        self._stale = False
        if self._mode == _INITIALIZATION:
            model, outputs, _ = self._start_values_cached(self._params(), self._inputs())
            values = self._values
            if model is None:
                for name in self._output_names:
                    values[name] = self._meta[name].start
            else:
                values.update(outputs)

    def _initialize(self) -> None:
        if self._mode in (_STEP, _TERMINATED):
            self._error(f"exitInitializationMode called in mode {self._mode!r}; ignored")
            return
        params = self._params()
        model, outputs, errors = self._start_values_cached(params, self._inputs())
        if model is not None:
            self._values.update(outputs)
            self._enter(_STEP, model, params, [], self._start_time)
            return
        self._enter(_INVALID, None, None, errors, self._time)
        for name in self._output_names:
            self._values[name] = self._meta[name].start
        for msg in errors:
            self._error(msg)
        self._error(f"initialization failed ({len(errors)} problem(s)); outputs keep their "
                    f"start values and every doStep will be rejected")

    def _convert_outputs(self, outs: Mapping[str, Any]):
        """(converted values, problems): every output present, Reals finite numbers."""
        problems = []
        converted = {}
        meta = self._meta
        for name in self._output_names:
            if name not in outs:
                problems.append(f"output {name} was not computed")
                continue
            v = outs[name]
            kind = meta[name].kind
            if kind == "real":
                try:
                    fv = float(v)
                except (TypeError, ValueError):
                    problems.append(f"output {name} = {v!r} is not a number")
                    continue
                if fv - fv != 0.0:          # NaN or +/-inf
                    problems.append(f"output {name} = {format_value(fv)} is not finite")
                converted[name] = fv
            else:
                converted[name] = int(v) if kind == "integer" else bool(v)
        return converted, problems

    def step(self, t: float, h: float, inputs: Optional[Dict[str, float]] = None):  # hot
        """doStep from ``t`` to ``t + h``: every check of doStep, each made once (the
        step plan's ``first_failure``) and its message written here, then the step
        itself.  ``inputs``: the dict of every Real input (the FMU binary's, stored
        here into the instance's values as fmi2SetReal stores them), or None to read
        them from the instance's values.  The outputs as :meth:`value_buffer` orders
        them (the Real outputs, then the Integer ones), None if the step was rejected
        (logged; model, outputs and time as they were), or the FMI status of
        :attr:`step_refused` when the binary's life cycle does not allow doStep.

        The checks, in this order: the instance in step mode with a valid model; a
        finite step size > 0 at a finite time; the time continuing the instance's
        clock (the end of its last good step, its restored state's time or its start
        time) within :data:`TIME_TOLERANCE`; the step size within
        :attr:`max_step_size`; every Real input finite and within its declared
        bounds.  An exception of the model other than ``ValueError`` is logged as an
        internal error (:meth:`step_failed`) and rejects the step; a
        ``KeyboardInterrupt`` (or another ``BaseException``) propagates."""
        try:
            if inputs is not None:      # the binary hands them over only in step mode
                self._values.update(inputs)
            if self._mode != _STEP:
                return self._not_stepping(t)
            plan = self._step_plan or self._make_step_plan()
            if inputs is None or plan.partial:
                inputs = plan.read_inputs(self._values)
            failed = plan.first_failure(inputs, t, h, self._time)
            if failed and self._rejected(failed, t, h):
                return None
            # the step: the undo saved, the model's advance, the outputs checked and
            # stored, the clock moved
            if self._pending_restore is not None:
                self._settle()
            model = self._model
            saver = self._saver
            if saver is None or saver[0] is not model:
                saver = self._step_saver(model)
            _, take, restore = saver
            saved = take() if take is not None else None
            values = self._values
            try:
                outs = self.advance(model, t, h, inputs)
                try:    # every output there, the Reals convert and are finite: stored
                    result = plan.store_outputs(outs, values)
                except Exception:
                    result = None
                if result is None:              # the checked loop says what is wrong
                    converted, problems = self._convert_outputs(outs)
                else:
                    problems = None
            except ValueError as exc:
                self._rollback(model, saved, f"doStep at t = {format_value(t)} s", restore)
                self._error(f"doStep at t = {format_value(t)} s, h = {format_value(h)} s rejected: "
                            f"{exc}; state and outputs kept at their last values")
                return None
            except Exception:
                self._rollback(model, saved, f"doStep at t = {format_value(t)} s", restore)
                raise                       # logged below as an internal error
            except BaseException:
                # KeyboardInterrupt (or SystemExit): restore at the next use, return now
                self._pending_restore = [saved, restore]
                raise
            if problems:
                self._rollback(model, saved, f"doStep at t = {format_value(t)} s", restore)
                for msg in problems:
                    self._error(msg)
                self._error(f"doStep at t = {format_value(t)} s rejected; state and outputs kept at "
                            f"their last values")
                return None
            if result is None:
                values.update(converted)
                result = plan.buffered_outputs(values)
            self._time = t + h
            return result
        except Exception as exc:  # a bug, not a misuse: log it and reject the step
            self.step_failed(t, exc)
            return None

    def _make_step_plan(self) -> _StepPlan:
        self._step_plan = _StepPlan(self)
        return self._step_plan

    def _not_stepping(self, t: float) -> Optional[int]:
        """Log why a doStep in a mode other than step mode is rejected: the FMU
        binary's refusal (its status) if its life cycle does not allow doStep, else
        this mode's reason (None)."""
        if self.step_refused is not None:
            status = self.step_refused()
            if status is not None:
                return status
        mode = self._mode
        if mode in (_INVALID, _BROKEN):
            for msg in self._config_errors:
                self._error(msg)
        if mode == _INVALID:
            self._error(f"doStep at t = {format_value(t)} s rejected: the instance was "
                        f"initialized with invalid parameters or initial inputs (see above; "
                        f"{self._fmi('Reset')} to start again)")
        elif mode == _BROKEN:
            self._error(f"doStep at t = {format_value(t)} s rejected: the instance's model "
                        f"state is lost (see above; {self._fmi('SetFMUstate')} or "
                        f"{self._fmi('Reset')} to go on)")
        else:
            self._error(f"doStep at t = {format_value(t)} s rejected: not allowed in mode "
                        f"{mode!r} (call exitInitializationMode first)")
        return None

    def _rejected(self, failed: int, t: float, h: float) -> bool:
        """Log the message of the check ``failed`` (``first_failure``'s code) of a
        doStep from ``t`` with step size ``h``.  True: the step is rejected (False only
        when the inputs' quick test failed on finite inputs whose sum overflows and
        every one is within its bounds)."""
        if failed == _BAD_STEP_SIZE:
            self._error(f"doStep rejected: communicationStepSize = {format_value(h)} s at "
                        f"currentCommunicationPoint = {format_value(t)} s; allowed range is a "
                        f"finite step size > 0 s at a finite time")
        elif failed == _BAD_TIME:
            clock = self._time
            tol = _time_tolerance(clock, h)
            self._error(f"doStep rejected: currentCommunicationPoint = {format_value(t)} s "
                        f"does not continue this instance's time {format_value(clock)} s "
                        f"(the end of its last successful step, its restored state or its "
                        f"start time); allowed is {format_value(clock)} s within "
                        f"{_num(tol)} s; state, outputs and time kept")
        elif failed == _ABOVE_MAX_STEP:
            max_h = self.max_step_size
            self._error(f"doStep at t = {format_value(t)} s rejected: communicationStepSize = "
                        f"{format_value(h)} s is above this FMU's maximum step size "
                        f"max_step_size = {_num(max_h)} s; allowed range is (0, {_num(max_h)}] s "
                        f"(take several steps); state and outputs kept at their last values")
        else:                   # _BAD_INPUT: name each input that is wrong
            values = self._values
            bad = []
            for name in self._input_names:
                v = values[name]
                meta = self._meta[name]
                reason = meta.check(v) if meta.kind == "real" else None
                if reason is not None:
                    unit = meta.unit
                    unit_txt = f" {unit}" if unit and unit != "1" and math.isfinite(v) else ""
                    bad.append(f"input {name} = {format_value(v)}{unit_txt} {reason}")
            if not bad:
                return False
            for msg in bad:
                self._error(msg)
            self._error(f"doStep at t = {format_value(t)} s rejected; state and outputs kept at "
                        f"their last values")
        return True

    def _rollback(self, model, saved, what: str, restore=None) -> None:
        """Restore the model state saved before a failed call (with ``restore``, by
        default :meth:`set_model_state`); if even that fails the instance is *broken*
        (every doStep rejected until a state is set or fmi2Reset)."""
        if restore is None:
            restore = self.set_model_state
        try:
            restore(model, saved)
        except Exception as exc:
            self._mode = _BROKEN
            self._config_errors = [f"{what}: the model state saved before the call could not "
                                   f"be restored: {type(exc).__name__}: {exc}"]
            self._error(self._config_errors[0])
        except BaseException:
            self._pending_restore = [saved, restore]
            raise

    def _settle(self) -> None:
        """Carry out a restore left pending by an interrupted step."""
        pending = self._pending_restore
        if pending is None:
            return
        model = self._model
        try:
            pending[1](model, pending[0])
        except Exception as exc:
            self._pending_restore = None
            self._mode = _BROKEN
            self._config_errors = [f"the model state saved before an interrupted step could not "
                                   f"be restored: {type(exc).__name__}: {exc}"]
            self._error(self._config_errors[0])
            return
        self._pending_restore = None

    # variable access ------------------------------------------------------------
    # get_real/set_real have a fast path (the 80 Hz loop); anything it cannot
    # handle goes to the checked path, which raises FmuError (fmi2Error) for an
    # unknown value reference, a type mismatch, an output or a fixed parameter,
    # and then sets nothing.
    def _lookup(self, vr, kind: str, action: str) -> _Meta:
        meta = self._by_vr.get(vr)
        if meta is None:
            raise FmuError(f"{action}: unknown value reference {vr!r}")
        if meta.kind != kind:
            raise FmuError(f"{action}: variable {meta.name} (value reference {vr}) is of type "
                           f"{meta.kind}, not {kind}")
        return meta

    def _get(self, vrs, kind: str):
        if self._stale:
            self._refresh()
        action = f"get{kind.capitalize()}"
        values = self._values
        return [values[self._lookup(vr, kind, action).name] for vr in vrs]

    def get_real(self, vrs):
        if self._stale:
            self._refresh()
        values = self._values
        names = self._real_names
        try:
            return [values[names[vr]] for vr in vrs]
        except Exception:  # unknown or non-Real value reference: the checked path says which
            return self._get(vrs, "real")

    def get_integer(self, vrs):
        return self._get(vrs, "integer")

    def get_boolean(self, vrs):
        return self._get(vrs, "boolean")

    def get_string(self, vrs):
        vrs = list(vrs)
        if vrs:
            raise FmuError(f"getString: value reference {vrs[0]!r} is not a String variable "
                           f"(this FMU has none)")
        return []

    def _set(self, vrs, values, kind: str, convert) -> None:
        action = f"set{kind.capitalize()}"
        vrs = list(vrs)
        values = list(values)
        if len(vrs) != len(values):
            raise FmuError(f"{action}: {len(vrs)} value reference(s) but {len(values)} value(s); "
                           f"nothing set")
        updates = []
        for vr, value in zip(vrs, values):
            meta = self._lookup(vr, kind, action)
            if meta.causality == "output":
                raise FmuError(f"{action}: {meta.name} is an output and cannot be set; value "
                               f"{format_value(value)} not set (nothing set)")
            if meta.causality == "parameter" and self._mode not in (_INSTANTIATED, _INITIALIZATION):
                raise FmuError(f"{action}: parameter {meta.name} is fixed and cannot be changed "
                               f"after initialization (mode {self._mode!r}); value "
                               f"{format_value(value)} not set (nothing set; use "
                               f"{self._fmi('Reset')})")
            try:
                updates.append((meta.name, convert(value)))
            except (TypeError, ValueError, OverflowError):
                raise FmuError(f"{action}: {meta.name} = {value!r} is not a {kind} value; "
                               f"nothing set") from None
        store = self._values
        for name, v in updates:
            store[name] = v
        if self._follow:
            self._stale = True

    def set_real(self, vrs, values):
        names = self._real_inputs
        try:
            targets = [names[vr] for vr in vrs]
        except Exception:  # not all Real inputs: the checked path says what is wrong
            self._set(vrs, values, "real", float)
            return
        store = self._values
        for name, value in zip(targets, values):
            store[name] = float(value)
        if self._follow:
            self._stale = True

    def value_buffer(self):
        """What the FMU binary needs to serve fmi2GetReal, fmi2SetReal of the Real inputs
        and fmi2GetInteger of the Integer outputs from a C buffer (docs/fmu-binary.md,
        "The values in C"): ``(vrs, names, n_outputs, n_integer_outputs, n_inputs,
        store)``.

        ``vrs`` and ``names`` list the Real outputs, the Integer outputs, the Real
        inputs and the Real parameters, in that order; ``store`` is the dict that holds
        every variable's value by name (the one :meth:`get_real` reads and
        :meth:`set_real` writes, never rebound).  The binary relies on what this base
        guarantees: a step taken (:meth:`step`) changes only the outputs in ``store``
        and returns them in this order; a rejected one changes nothing; a Real input
        may be set by storing ``float(value)`` under its name in step mode (what
        :meth:`set_real` does, with nothing to check); every other change to the
        values comes from a call the binary does not buffer (initialization, a state,
        a reset)."""
        meta = self._meta
        groups = [[n for n in self._output_names if meta[n].kind == "real"],
                  [n for n in self._output_names if meta[n].kind == "integer"],
                  [n for n in self._input_names if meta[n].kind == "real"],
                  [n for n in self._param_names if meta[n].kind == "real"]]
        names = [n for group in groups for n in group]
        self._buffered = tuple(names)
        return ([meta[n].vr for n in names], names, len(groups[0]) + len(groups[1]),
                len(groups[1]), len(groups[2]), self._values)

    def buffered_values(self) -> tuple:
        """The values of :meth:`value_buffer`'s variables, in its order."""
        values = self._values
        return tuple(values[n] for n in self._buffered)

    def set_integer(self, vrs, values):
        self._set(vrs, values, "integer", int)

    def set_boolean(self, vrs, values):
        self._set(vrs, values, "boolean", bool)

    def set_string(self, vrs, values):
        vrs = list(vrs)
        if vrs:
            raise FmuError(f"setString: value reference {vrs[0]!r} is not a String variable "
                           f"(this FMU has none); nothing set")

    # FMU state -----------------------------------------------------------------------
    # A state is a JSON-like dict; _set_fmu_state validates all of it (and tries
    # the model state on the model, undoing that on failure) before it changes
    # anything, and raises FmuError naming the first problem.
    def _get_fmu_state(self):
        if self._mode == _BROKEN:
            raise FmuError(f"getFMUstate: the instance's model state is lost "
                           f"({'; '.join(self._config_errors)}); set a state or "
                           f"{self._fmi('Reset')} first")
        self._settle()
        if self._stale:
            self._refresh()
        try:
            model_state = None
            if self._model is not None:
                model_state = _plain_copy(self.get_model_state(self._model))
            return {
                "format": STATE_FORMAT,
                "model_name": self.modelName,
                "mode": self._mode,
                "start_time": self._start_time,
                "time": self._time,
                "values": dict(self._values),
                "model_params": dict(self._model_params) if self._model_params is not None else None,
                "model_state": model_state,
                "config_errors": list(self._config_errors),
            }
        except Exception as exc:
            raise FmuError(f"getFMUstate failed: {type(exc).__name__}: {exc}") from None

    def _set_fmu_state(self, state):
        where = "setFMUstate"
        self._check_identity(state, where)
        try:
            checked = self._check_state(state, where)
        except FmuError:
            raise
        except Exception as exc:
            raise FmuError(f"{where}: not a valid state of {self.modelName} "
                           f"({type(exc).__name__}: {exc}); state unchanged") from None
        values, mode, start_time, time, model_params, model_state, config_errors = checked
        # the model: the state must be accepted by the model and imply finite outputs
        model = None
        undo = None
        if model_params is not None:
            current = None if self._mode == _BROKEN else self._model
            if current is not None and self._model_params == model_params:
                model = current
                if self._pending_restore is not None:
                    undo = self._pending_restore        # where the model should be
                else:
                    undo = [_plain_copy(self.get_model_state(current)), self.set_model_state]
            else:
                try:
                    model = self.create_model(dict(model_params),
                                              {n: values[n] for n in self._input_names})
                except ValueError as exc:
                    raise FmuError(f"{where}: the state's parameters are rejected by the model: "
                                   f"{exc}; state unchanged") from None
            try:
                self.set_model_state(model, _plain_copy(model_state))
                implied = self.state_outputs(model)
                if implied is not None:
                    for name, v in implied.items():
                        if name in self._meta and self._meta[name].kind == "real" \
                                and not _finite_number(v):
                            raise ValueError(f"the model state implies output {name} = "
                                             f"{v!r}, not a finite number")
            except Exception as exc:
                if undo is not None:
                    self._rollback(model, undo[0], where, undo[1])
                    if self._mode != _BROKEN:
                        self._pending_restore = None
                raise FmuError(f"{where}: the state's model state is rejected: "
                               f"{type(exc).__name__}: {exc}; state unchanged") from None
            except BaseException:
                if undo is not None:
                    self._pending_restore = undo
                raise
        # commit: nothing below can fail (the state's outputs are consistent with its
        # inputs)
        self._values.update(values)
        self._start_time = start_time
        self._pending_restore = None
        self._enter(mode, model, model_params, config_errors, time)

    def _enter(self, mode: str, model, model_params, config_errors: List[str],
               time: float) -> None:
        """Put the instance in ``mode`` with ``model`` (None: none), the parameters it
        was built with, the reasons the instance is invalid and its clock; the outputs
        follow the parameters and inputs again before exitInitializationMode, and are
        up to date.  Nothing here can fail."""
        self._model = model
        self._model_params = model_params
        self._mode = mode
        self._time = time
        self._config_errors = config_errors
        self._follow = mode in (_INSTANTIATED, _INITIALIZATION)
        self._stale = False
        self._initial = None

    def _check_identity(self, state, where: str) -> None:
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise FmuError(f"{where}: not a state of an FMU of this project (format "
                           f"{state.get('format') if isinstance(state, dict) else type(state).__name__!r}, "
                           f"expected {STATE_FORMAT!r}); state unchanged")
        if state.get("model_name") != self.modelName:
            raise FmuError(f"{where}: the state belongs to FMU {state.get('model_name')!r}, not "
                           f"{self.modelName!r}; state unchanged")

    def _check_state(self, state, where: str):
        """Everything in ``state`` but the model state itself, checked and
        converted: (values, mode, start_time, time, model_params, model_state,
        config_errors).  FmuError naming the first problem."""
        tail = "; state unchanged" if where == "setFMUstate" else ""

        def bad(what):
            return FmuError(f"{where}: invalid state of {self.modelName}: {what}{tail}")

        keys = ("values", "mode", "start_time", "time", "model_params", "model_state",
                "config_errors")
        missing = [k for k in keys if k not in state]
        if missing:
            raise bad(f"missing field(s) {', '.join(missing)}")
        mode = state["mode"]
        if mode not in _MODES:
            raise bad(f"mode {mode!r} is not one of {', '.join(_MODES)}")
        times = {}
        for key in ("start_time", "time"):
            v = state[key]
            if not _finite_number(v):
                raise bad(f"{key} = {v!r} is not a finite number")
            times[key] = float(v)
        if times["time"] < times["start_time"]:
            raise bad(f"time = {times['time']!r} s is before start_time = "
                      f"{times['start_time']!r} s")
        raw = state["values"]
        if not isinstance(raw, dict):
            raise bad("values is not a mapping")
        names = set(self._values)
        if set(raw) != names:
            extra = sorted(set(raw) - names)
            lost = sorted(names - set(raw))
            raise bad("the variables do not match this FMU's"
                      + (f"; unknown: {', '.join(map(str, extra[:5]))}" if extra else "")
                      + (f"; missing: {', '.join(lost[:5])}" if lost else ""))
        values = {}
        for name, v in raw.items():
            meta = self._meta[name]
            # outputs are finite always; inputs and parameters as set by the
            # importer (checked where they are used: at initialization and doStep)
            values[name] = self._checked_value(meta, v, bad, finite=meta.causality == "output")
        params = state["model_params"]
        if params is None:
            if mode == _STEP:
                raise bad("mode 'step' without model parameters")
            if state["model_state"] is not None:
                raise bad("a model state without model parameters")
        else:
            if mode in (_INSTANTIATED, _INITIALIZATION, _INVALID):
                raise bad(f"model parameters in mode {mode!r}")
            if not isinstance(params, dict) or set(params) != set(self._param_names):
                raise bad("model_params do not match this FMU's parameters")
            checked = {}
            for name in self._param_names:
                meta = self._meta[name]
                v = self._checked_value(meta, params[name], bad, finite=True)
                reason = meta.check(v)
                if reason is not None:
                    raise bad(f"parameter {name} = {format_value(v)} {reason}")
                if v != values[name]:
                    raise bad(f"parameter {name} = {format_value(values[name])} differs from the "
                              f"value the model was built with, {format_value(v)}")
                checked[name] = v
            params = checked
        bad_number = _non_finite_leaf(state["model_state"])
        if bad_number is not None:
            raise bad(f"model state entry {bad_number}")
        errors = state["config_errors"]
        if not isinstance(errors, list) or not all(isinstance(e, str) for e in errors):
            raise bad("config_errors is not a list of strings")
        return (values, mode, times["start_time"], times["time"], params,
                state["model_state"], list(errors))

    @staticmethod
    def _checked_value(meta: _Meta, v, bad, finite: bool):
        kind = meta.kind
        if kind == "real":
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise bad(f"{meta.name} = {v!r} is not a Real")
            if finite and not math.isfinite(v):
                raise bad(f"{meta.causality} {meta.name} = {v!r} is not finite")
            return float(v)
        if kind == "integer":
            if isinstance(v, bool) or not isinstance(v, int):
                raise bad(f"{meta.name} = {v!r} is not an Integer")
            reason = meta.check(v)
            if reason is not None:
                raise bad(f"{meta.causality} {meta.name} = {v!r} {reason}")
            return v
        if not isinstance(v, bool):
            raise bad(f"{meta.name} = {v!r} is not a Boolean")
        return v

    def _fmu_state_to_bytes(self, state) -> bytes:
        try:
            return json.dumps(state, sort_keys=True, separators=(",", ":")).encode("utf-8")
        except Exception as exc:
            raise FmuError(f"serializeFMUstate failed: {type(exc).__name__}: {exc}") from None

    def _fmu_state_from_bytes(self, data: bytes):
        where = "deSerializeFMUstate"
        try:
            state = json.loads(bytes(data).decode("utf-8"))
        except Exception as exc:
            raise FmuError(f"{where}: the bytes are not a serialized state of {self.modelName} "
                           f"({type(exc).__name__}: {exc})") from None
        self._check_identity(state, where)
        try:
            self._check_state(state, where)
        except FmuError:
            raise
        except Exception as exc:
            raise FmuError(f"{where}: not a valid state of {self.modelName} "
                           f"({type(exc).__name__}: {exc})") from None
        return state


def _restore_snapshot(model, saved) -> None:
    """Put ``model`` back to its own ``snapshot()`` ``saved``."""
    model.restore(saved)


def _finite_number(v) -> bool:
    return (not isinstance(v, bool) and isinstance(v, (int, float))
            and math.isfinite(v))


def _non_finite_leaf(obj, path="") -> Optional[str]:
    """Where ``obj`` (JSON-like data) holds a non-finite float, else None."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else f"{path or 'value'} = {obj!r}"
    if isinstance(obj, dict):
        for k, v in obj.items():
            found = _non_finite_leaf(v, f"{path}[{k!r}]")
            if found is not None:
                return found
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            found = _non_finite_leaf(v, f"{path}[{i}]")
            if found is not None:
                return found
    return None


def _plain_copy(obj):
    """Deep copy of JSON-like data (dicts, lists, tuples, scalars)."""
    if isinstance(obj, dict):
        return {k: _plain_copy(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain_copy(v) for v in obj]
    return obj
