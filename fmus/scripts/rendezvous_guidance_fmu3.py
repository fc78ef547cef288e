"""RendezvousGuidanceFmi3.fmu: FMI 3.0 co-simulation adapter over guidance_fmu.law.

Built with pythonfmu3.  The same variables as the FMI 2.0 ``RendezvousGuidance.fmu``
(names, units, descriptions and parameter ranges from :mod:`guidance_fmu.interface`
and :data:`guidance_fmu.law.PARAMETERS`), declared natively: ``Float64`` variables
with ``unit`` attributes and the ``UnitDefinitions`` they use; ``mode`` is an
``Int32`` output.  The same step semantics: doStep(t, h) runs one guidance update on
the inputs set for time t and advances the adaptive gain over h; the outputs after
the step are the commands to hold over the next one.  Before the first step (in
Initialization Mode, computed when read after a set, and at exitInitializationMode)
the outputs are the law's for the inputs as they are set, with the law's state
unchanged; zero commands and ``gain`` = gain_min while an
airspeed input is not > 0.  ``ModelStructure`` says so: every ``InitialUnknown``
depends on every input (and the parameters), no ``Output`` on an input set after a
step.

Problems are logged with status error and reported through fmi3DoStep's status, as
FMI 3.0 allows (the FMU's bridge, ``fmus/fmi3_bridge.py``, passes a step's status
through):

* a parameter out of range (checked at exitInitializationMode): every later doStep
  returns **fmi3Error**, outputs keep their start values;
* a non-finite input: that doStep returns **fmi3Discard**, the step is rejected and
  state and outputs stay as they were, so the importer may fix the input and retry.

The FMU state (``canGetAndSetFMUState``, ``canSerializeFMUState``) is everything:
every variable's value, the clock, the initialization error, and the law's
parameters and internal state (engaged latch, adaptive gain); a restore is
bit-identical.  A state is checked completely before anything is applied: one that
is not a state of this FMU, or is corrupt, raises :class:`FmuError` (fmi3Error,
the instance unchanged).  The serialized form is JSON (floats round-trip exactly).

The file name is the module name inside the host process: unique among the FMUs,
and different from the FMI 2.0 script's, so both FMUs can run in one process.
"""

import json
import math

from pythonfmu3 import (Fmi3Causality, Fmi3Initial, Fmi3Slave, Fmi3Status,
                        Fmi3StepResult, Fmi3Variability, Float64, Int32, Unit)

from rendezvous_units import UNIT_EXPONENTS

from guidance_fmu.interface import AIRSPEED_INPUTS, AIRSPEED_START
from guidance_fmu.interface import MODE_DESCRIPTION, OUTPUTS, STATE_INPUTS
from guidance_fmu.interface import inputs as input_variables
from guidance_fmu.law import (PARAMETERS, AircraftState, GuidanceParams,
                              RendezvousGuidance)

#: Version tag stored in every FMU state.
STATE_FORMAT = "rendezvous-fmu3-state-1"


class FmuError(Exception):
    """A call that fails with fmi3Error and changes nothing (the bridge's status
    contract: the integer ``fmi_status`` is the FMI status returned)."""

    fmi_status = 3


#: The units the variables use, with their SI base-unit exponents (from the table
#: every FMU bundles, in its order).
UNITS = {u: e for u, e in UNIT_EXPONENTS.items()
         if u in {spec.unit for spec in PARAMETERS} | {unit for _, unit, _ in input_variables()}
         | {unit for _, unit, _ in OUTPUTS} | {"s"}}


class _Float64(Float64):
    """Float64 with optional min/max and a start value that round-trips (repr)."""

    def __init__(self, name, minimum=None, maximum=None, **kwargs):
        super().__init__(name, **kwargs)
        self._bounds = (minimum, maximum)

    def to_xml(self):
        node = super().to_xml()
        if "start" in node.attrib and self.start is not None:
            node.set("start", repr(float(self.start)))
        lo, hi = self._bounds
        if lo is not None:
            node.set("min", repr(float(lo)))
        if hi is not None:
            node.set("max", repr(float(hi)))
        return node


class RendezvousGuidanceFmi3(Fmi3Slave):
    """The guidance law as an FMI 3.0 co-simulation slave."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "RendezvousGuidanceFmi3"
        self.description = (
            "Adaptive proportional-navigation rendezvous guidance with a rendezvous-point "
            "estimator and a coupled velocity controller (SI units; FMI 3.0)")
        self.author = "rendezvous-fmi"
        self.license = "MIT"
        self.register_units([Unit(name, **exps) for name, exps in UNITS.items()])
        self._values = {}
        self._law = None
        self._error = None          # why the instance is unusable, or None
        self._time = 0.0
        # outputs on demand in Initialization Mode (as the FMI 2.0 FMUs' base): a set
        # marks them stale, a get or the exit computes them
        self._follow = True
        self._stale = False
        self._init_mode = False
        self.register_variable(_Float64("time", unit="s", causality=Fmi3Causality.independent,
                                        variability=Fmi3Variability.continuous,
                                        description="simulation time",
                                        getter=lambda: self._time), nested=False)
        self._param_names = [spec.name for spec in PARAMETERS]
        self._input_names = [name for name, _, _ in input_variables()]
        for spec in PARAMETERS:
            self._add(spec.name, spec.default, spec.unit, spec.description,
                      Fmi3Causality.parameter, Fmi3Variability.fixed, Fmi3Initial.exact,
                      minimum=spec.minimum if spec.min_inclusive else None,
                      maximum=spec.maximum)
        for name, unit, text in input_variables():
            start = AIRSPEED_START if name in AIRSPEED_INPUTS else 0.0
            self._add(name, start, unit, text, Fmi3Causality.input, Fmi3Variability.continuous)
        self._values["mode"] = 0
        self.register_variable(Int32("mode", causality=Fmi3Causality.output,
                                     variability=Fmi3Variability.discrete,
                                     description=MODE_DESCRIPTION,
                                     getter=lambda: self._values["mode"]), nested=False)
        for name, unit, text in OUTPUTS:
            self._add(name, 0.0, unit, text, Fmi3Causality.output, Fmi3Variability.continuous)

    def to_xml(self, model_options=None):
        """pythonfmu3's model description with the dependencies declared: no ``Output``
        depends on an input set after a step (``dependencies=""``: the outputs of
        doStep(t, h) are computed from the inputs set for t); every ``InitialUnknown``
        on every input and parameter (which inputs matter changes with the law's
        mode and its limits)."""
        root = super().to_xml(model_options or {})
        refs = {v.name: v.value_reference for v in self.vars.values()}
        known = " ".join(str(refs[n]) for n in sorted(self._param_names + self._input_names,
                                                     key=refs.get))
        for node in root.iterfind("ModelStructure/Output"):
            node.set("dependencies", "")
        for node in root.iterfind("ModelStructure/InitialUnknown"):
            node.set("dependencies", known)
        return root

    def _add(self, name, start, unit, description, causality, variability, initial=None,
             minimum=None, maximum=None):
        self._values[name] = float(start)
        settable = causality in (Fmi3Causality.parameter, Fmi3Causality.input)
        var = _Float64(name, minimum=minimum, maximum=maximum,
                       start=float(start) if settable else None, unit=unit,
                       causality=causality, variability=variability, initial=initial,
                       description=description,
                       getter=lambda: self._values[name],
                       setter=(lambda v: self._set(name, v)) if settable else None)
        self.register_variable(var, nested=False)

    def _set(self, name, value):
        try:
            self._values[name] = float(value)
        except (TypeError, ValueError):
            self.log(f"[{self.instance_name}] {name} = {value!r} is not a number; ignored",
                     Fmi3Status.error)
        if self._follow:
            self._stale = True

    def get_float64(self, vrs):
        if self._stale:
            self._refresh()
        return super().get_float64(vrs)

    def get_int32(self, vrs):
        if self._stale:
            self._refresh()
        return super().get_int32(vrs)

    def _params(self):
        return {n: self._values[n] for n in self._param_names}

    def _new_law(self, params):
        bad = [n for n, v in params.items() if not math.isfinite(v)]
        if bad:
            raise ValueError(f"parameter {bad[0]} = {params[bad[0]]!r} is not finite")
        return RendezvousGuidance(GuidanceParams(**params))

    def _start_outputs(self, law):
        """The outputs at the start time for the inputs as they are set: the law's
        (``evaluate``: its state unchanged), or zero commands, mode 0 and the law's gain
        while an input is not finite or an airspeed not > 0."""
        v = self._values
        usable = all(math.isfinite(v[n]) for n in self._input_names) \
            and all(v[n] > 0.0 for n in AIRSPEED_INPUTS)
        out = None
        if usable:
            try:
                out = law.evaluate(self._state("receiver"), self._state("tanker"))
            except ValueError:
                out = None
        if out is None:
            values = {name: 0.0 for name, _, _ in OUTPUTS}
            values["gain"] = law.gain
            return values, 0
        values = {name: float(getattr(out, name)) for name, _, _ in OUTPUTS}
        if not all(math.isfinite(x) for x in values.values()):
            values = {name: 0.0 for name, _, _ in OUTPUTS}
            values["gain"] = law.gain
            return values, 0
        return values, int(out.mode)

    def _refresh(self):
        """In Initialization Mode, the outputs made consistent with the parameters and
        inputs: from a law made of the current parameters (the start values while
        they are not valid; exitInitializationMode says why)."""
        self._stale = False
        if self._init_mode:
            try:
                law = self._new_law(self._params())
            except Exception:       # exitInitializationMode says what is wrong
                for name, _, _ in OUTPUTS:
                    self._values[name] = 0.0
                self._values["mode"] = 0
                return
        else:
            return
        values, mode = self._start_outputs(law)
        self._values.update(values)
        self._values["mode"] = mode

    # -------------------------------------------------------------- life cycle
    def setup_experiment(self, start_time):
        try:
            self._time = float(start_time)
        except (TypeError, ValueError):
            pass

    def enter_initialization_mode(self):
        super().enter_initialization_mode()
        self._init_mode = True
        self._stale = True

    def exit_initialization_mode(self):
        self._init_mode = self._follow = self._stale = False
        try:
            self._law = self._new_law(self._params())
            values, mode = self._start_outputs(self._law)
            self._values.update(values)
            self._values["mode"] = mode
            self._error = None
        except Exception as exc:      # a bad parameter (ValueError) or anything else
            self._law = None
            self._error = f"initialization failed: {exc}"
            self.log(f"[{self.instance_name}] {self._error}; every doStep will return "
                     f"fmi3Error", Fmi3Status.error)

    def do_step(self, current_time, step_size):
        try:
            return self._do_step(current_time, step_size)
        except Exception as exc:      # never let an exception reach the wrapper
            self.log(f"[{self.instance_name}] internal error in doStep at t = "
                     f"{current_time!r} s: {type(exc).__name__}: {exc}", Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.error)

    def _do_step(self, t, h):
        if self._law is None:
            self.log(f"[{self.instance_name}] doStep at t = {t!r} s rejected: "
                     f"{self._error or 'not initialized'}", Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.error)
        v = self._values
        bad = [f"input {n} = {v[n]!r} is not finite" for n in self._input_names
               if not math.isfinite(v[n])]
        bad += [f"input {n} = {v[n]!r} m/s is out of range; allowed range is > 0 m/s"
                for n in AIRSPEED_INPUTS if math.isfinite(v[n]) and not v[n] > 0.0]
        if bad:
            for text in bad:
                self.log(f"[{self.instance_name}] {text}; step at t = {t!r} s rejected",
                         Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.discard)
        saved = self._law.get_state()
        try:
            out = self._law.update(self._state("receiver"), self._state("tanker"), h)
        except ValueError as exc:     # e.g. a step size that is not positive
            self._law.set_state(saved)
            self.log(f"[{self.instance_name}] step at t = {t!r} s rejected: {exc}",
                     Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.discard)
        except BaseException:         # Ctrl-C inside the law: the step did not happen
            self._law.set_state(saved)
            raise
        values = {name: float(getattr(out, name)) for name, _, _ in OUTPUTS}
        if not all(math.isfinite(x) for x in values.values()):
            self._law.set_state(saved)
            self.log(f"[{self.instance_name}] step at t = {t!r} s gave a non-finite output; "
                     f"rejected", Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.discard)
        v.update(values)
        v["mode"] = int(out.mode)
        self._time = t + h
        return Fmi3StepResult(status=Fmi3Status.ok)

    def _state(self, who):
        v = self._values
        turn_rate = v["tanker_turn_rate"] if who == "tanker" else 0.0
        return AircraftState(*(v[f"{who}_{n}"] for n, _, _ in STATE_INPUTS), turn_rate)

    # -------------------------------------------------------------- FMU state
    def _get_fmu_state(self):
        if self._stale:
            self._refresh()
        law = None
        if self._law is not None:
            law = {"params": {n: float(getattr(self._law.params, n)) for n in self._param_names},
                   "state": dict(self._law.get_state())}
        return {"format": STATE_FORMAT, "model_name": "RendezvousGuidanceFmi3",
                "time": self._time, "values": dict(self._values), "error": self._error,
                "law": law}

    def _set_fmu_state(self, state):
        time, values, error, law = self._checked_state(state, "fmi3SetFMUState")
        # commit: nothing below can fail
        self._values.update(values)
        self._time = time
        self._error = error
        self._law = law
        self._follow = self._init_mode      # outputs on demand until the exit
        self._stale = False

    def _fmu_state_to_bytes(self, state):
        return json.dumps(state, sort_keys=True).encode("utf-8")

    def _fmu_state_from_bytes(self, data):
        where = "fmi3DeserializeFMUState"
        try:
            state = json.loads(bytes(data).decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            raise FmuError(f"{where}: the bytes are not a serialized state of this FMU "
                           f"({type(exc).__name__})") from None
        self._checked_state(state, where)
        return state

    def _checked_state(self, state, where):
        """(time, values, error, law) of ``state``, every part checked; the law is a
        new object.  FmuError naming the first problem; nothing is changed."""
        def bad(what):
            return FmuError(f"{where}: not a valid state of RendezvousGuidanceFmi3: {what}; "
                            f"state unchanged")

        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT \
                or state.get("model_name") != "RendezvousGuidanceFmi3":
            raise bad("not a state of this FMU (format / model_name)")
        keys = {"format", "model_name", "time", "values", "error", "law"}
        if set(state) != keys:
            raise bad(f"fields {sorted(map(str, state))} are not {sorted(keys)}")
        time = state["time"]
        if not _real(time) or not math.isfinite(time):
            raise bad(f"time = {time!r} is not a finite number")
        raw = state["values"]
        if not isinstance(raw, dict) or set(raw) != set(self._values):
            raise bad("the variables do not match this FMU's")
        outputs = {name for name, _, _ in OUTPUTS}
        values = {}
        for name, v in raw.items():
            if name == "mode":
                if isinstance(v, bool) or not isinstance(v, int) or v not in (0, 1, 2):
                    raise bad(f"mode = {v!r} is not 0, 1 or 2")
                values[name] = v
                continue
            if not _real(v):
                raise bad(f"{name} = {v!r} is not a number")
            if name in outputs and not math.isfinite(v):
                raise bad(f"output {name} = {v!r} is not finite")
            values[name] = float(v)
        error = state["error"]
        if error is not None and not isinstance(error, str):
            raise bad(f"error = {error!r} is not a message")
        law = state["law"]
        if law is not None:
            if error is not None:
                raise bad("a law state together with an initialization error")
            if not isinstance(law, dict) or set(law) != {"params", "state"}:
                raise bad("law is not {params, state}")
            params = law["params"]
            if not isinstance(params, dict) or set(params) != set(self._param_names) \
                    or not all(_real(p) for p in params.values()):
                raise bad("the law's parameters do not match this FMU's")
            try:
                model = RendezvousGuidance(GuidanceParams(**{n: float(p)
                                                             for n, p in params.items()}))
            except ValueError as exc:
                raise bad(f"the law's parameters are rejected: {exc}") from None
            ls = law["state"]
            if not isinstance(ls, dict) or not {"engaged", "gain"} <= set(ls) \
                    or not set(ls) <= set(model.get_state()):
                raise bad(f"{ls!r} is not a guidance law state")
            engaged, gain = ls["engaged"], ls["gain"]
            p = model.params
            if not isinstance(engaged, bool):
                raise bad(f"engaged = {engaged!r} is not a boolean")
            if not _real(gain) or not p.gain_min <= gain <= p.gain_max:
                raise bad(f"gain = {gain!r} is out of range; allowed range is "
                          f"[{p.gain_min!r}, {p.gain_max!r}] (gain_min..gain_max)")
            try:
                model.set_state(dict(ls, gain=float(gain)))      # checks the turn-back's
            except ValueError as exc:
                raise bad(str(exc)) from None
            law = model
        return float(time), values, error, law


def _real(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)
