"""The FMU base's status contract (fmus/scripts/rendezvous_fmu_base.py), at the Python level.

A small toy slave (no law, no JSBSim) is driven by calling its Python methods
as the FMU binary's bridge does.  What is checked is what the bridge turns into
FMI statuses: ``do_step`` returning False is fmi2Discard, :class:`FmuError` is
fmi2Error (message logged by the bridge, so the slave logs nothing of its own),
``KeyboardInterrupt`` propagates; and that every failed call leaves the
instance exactly as it was.
"""

from __future__ import annotations

import json
import math

import pytest

from fmu_support import fmu_script

fmi_slave_base = fmu_script("rendezvous_fmu_base")
STATE_FORMAT, FmuError = fmi_slave_base.STATE_FORMAT, fmi_slave_base.FmuError
FmuSlaveBase, ParameterError = fmi_slave_base.FmuSlaveBase, fmi_slave_base.ParameterError

# inputs that make the toy model misbehave during a step (after it has changed)
U_VALUE_ERROR = 666.0      # ValueError: the step is rejected (model error)
U_INTERRUPT = 777.0        # KeyboardInterrupt inside advance
U_BUG = 888.0              # RuntimeError: an internal error
U_INF_OUTPUT = 999.0       # a non-finite output


class Integrator:
    """x' = gain * u; y = scale * x; counts its steps."""

    def __init__(self, gain, scale):
        self.gain = gain
        self.scale = scale
        self.x = 0.0
        self.n = 0

    def step(self, u, h):
        self.x += self.gain * u * h
        self.n += 1

    def outputs(self):
        return {"y": self.scale * self.x}

    def get_state(self):
        return {"x": self.x, "n": self.n}

    def set_state(self, state):
        x, n = state["x"], state["n"]
        if not isinstance(x, float) or not isinstance(n, int) or n < 0:
            raise ValueError(f"not an Integrator state: {state!r}")
        self.x, self.n = x, n


class ToySlave(FmuSlaveBase):
    model_name = "Toy"
    model_description = "Toy integrator for the base's contract tests"
    max_step_size = 5.0

    def define_variables(self):
        self.add_parameter("gain", 1.0, "1/s", "Integrator gain", min=0.0, min_open=True)
        self.add_parameter("scale", 1.0, "1", "Output scale (not 7)")
        self.add_input("u", 0.0, "1", "Input")
        self.add_input("speed", 1.0, "m/s", "A positive input", min=0.0, min_open=True)
        self.add_output("y", "1", "Scaled state")
        self.add_integer_output("steps", "Steps taken")

    def create_model(self, params, inputs):
        if params["scale"] == 7.0:
            raise ParameterError("scale", 7.0, "any value but 7")
        return Integrator(params["gain"], params["scale"])

    def initial_outputs(self, model, start_time, inputs):
        return {"y": model.scale * model.x, "steps": 0}

    def advance(self, model, t, h, inputs):
        u = inputs["u"]
        model.step(u, h)
        if u == U_VALUE_ERROR:
            raise ValueError("u = 666 is not allowed")
        if u == U_INTERRUPT:
            raise KeyboardInterrupt
        if u == U_BUG:
            raise RuntimeError("a bug")
        y = model.scale * model.x
        return {"y": math.inf if u == U_INF_OUTPUT else y, "steps": model.n}


@pytest.fixture
def make(tmp_path):
    def factory(params=None, start=0.0):
        s = ToySlave(instance_name="t", resources=str(tmp_path))
        s.setup_experiment(start)
        s.enter_initialization_mode()
        for name, v in (params or {}).items():
            s.set_real([vr(s, name)], [v])
        s.exit_initialization_mode()
        return s
    return factory


def vr(slave, name):
    return slave._meta[name].vr


def set_u(slave, u):
    slave.set_real([vr(slave, "u")], [u])


def outputs(slave):
    return slave.get_real([vr(slave, "y")]) + slave.get_integer([vr(slave, "steps")])


def snapshot(slave):
    """Everything observable: the FMU state (values, model state, clock, mode)."""
    return json.dumps(slave._get_fmu_state(), sort_keys=True)


def errors(slave):
    return [m.msg for m in slave.log_queue]


def run(slave, n, h=0.25, t0=0.0, u=1.0):
    set_u(slave, u)
    for k in range(n):
        assert slave.do_step(t0 + k * h, h) is True


def test_fmu_error_is_fmi2_error_and_exported():
    assert FmuError.fmi_status == 3
    assert issubclass(FmuError, Exception)
    assert "FmuError" in fmi_slave_base.__all__


# ----------------------------------------------------------------- parameters
def test_invalid_parameter_is_logged_and_every_step_is_discarded(make):
    s = make({"gain": -1.0})
    text = "\n".join(errors(s))
    assert "parameter gain = -1.0 1/s is out of range; allowed range is > 0 1/s" in text
    assert outputs(s) == [0.0, 0]
    assert s.do_step(0.0, 0.25) is False
    assert "initialized with invalid parameters" in errors(s)[-1]


def test_invalid_parameter_combination_from_the_model(make):
    s = make({"scale": 7.0})
    assert any("scale = 7.0 is out of range; allowed range is any value but 7" in m
               for m in errors(s))
    assert s.do_step(0.0, 0.25) is False


# ----------------------------------------------------------- rejected steps
@pytest.mark.parametrize("bad_u, message", [
    (U_VALUE_ERROR, "u = 666 is not allowed"),
    (U_INF_OUTPUT, "output y = inf is not finite"),
    (U_BUG, "internal error in doStep at t = 1.0 s: RuntimeError: a bug"),
])
def test_a_rejected_step_is_discarded_and_rolled_back(make, bad_u, message):
    s = make({"gain": 2.0})
    run(s, 4)
    before = snapshot(s)
    set_u(s, bad_u)
    assert s.do_step(1.0, 0.25) is False
    assert any(message in m for m in errors(s)), errors(s)
    set_u(s, 1.0)
    assert snapshot(s) == before                               # model, outputs, clock kept
    assert s.do_step(1.0, 0.25) is True                        # retry from the same time
    ref = make({"gain": 2.0})
    run(ref, 5)
    assert outputs(s) == outputs(ref) and snapshot(s) == snapshot(ref)


def test_out_of_range_input_is_discarded(make):
    s = make()
    run(s, 2)
    before = snapshot(s)
    s.set_real([vr(s, "speed")], [0.0])
    assert s.do_step(0.5, 0.25) is False
    assert any("input speed = 0.0 m/s is out of range; allowed range is > 0 m/s" in m
               for m in errors(s))
    s.set_real([vr(s, "speed")], [1.0])
    assert snapshot(s) == before


def test_step_size_above_the_maximum_is_discarded(make):
    s = make()
    before = snapshot(s)
    assert s.do_step(0.0, 5.5) is False
    assert any("communicationStepSize = 5.5 s is above this FMU's maximum step size "
               "max_step_size = 5 s" in m for m in errors(s))
    assert snapshot(s) == before
    assert s.do_step(0.0, 5.0) is True


@pytest.mark.parametrize("t, h", [(math.nan, 0.25), (math.inf, 0.25), (0.0, math.nan),
                                  (0.0, math.inf), (0.0, 0.0), (0.0, -0.25)])
def test_non_finite_or_non_positive_time_and_step_are_discarded(make, t, h):
    s = make()
    before = snapshot(s)
    assert s.do_step(t, h) is False
    assert snapshot(s) == before


# ------------------------------------------------------------------- time
def test_a_time_that_does_not_continue_the_clock_is_discarded(make):
    s = make(start=2.0)
    assert s.do_step(0.0, 0.25) is False                       # not the start time
    assert any("currentCommunicationPoint = 0.0 s does not continue this instance's time "
               "2.0 s" in m for m in errors(s))
    assert s.do_step(2.0, 0.0125) is True
    before = snapshot(s)
    for t in (-5.0, 2.0, 2.025, 2.0125 + 1e-6):               # back, repeat, skip, off
        assert s.do_step(t, 0.0125) is False, t
    assert snapshot(s) == before
    assert s.do_step(2.0125, 0.0125) is True


def test_rounding_of_t_equals_n_times_h_is_accepted(make):
    """The master's t = t0 + n*h against the instance's previous t + h."""
    s = make(start=3.7)
    set_u(s, 1.0)
    h = 0.01
    for n in range(3000):
        assert s.do_step(3.7 + n * h, h) is True, n
    # ... and so is a master accumulating t += h
    t = s._time
    for _ in range(3000):
        assert s.do_step(t, h) is True
        t += h
    # a mismatch just above the tolerance is not
    clock = s._time
    assert s.do_step(clock + 2e-9 * clock, h) is False
    assert s.do_step(clock + 0.5e-9 * clock, h) is True


def test_the_clock_follows_a_restored_state(make):
    s = make()
    run(s, 4)                                                  # clock 1.0
    saved = s._get_fmu_state()
    run(s, 4, t0=1.0)                                          # clock 2.0
    s._set_fmu_state(saved)
    assert s.do_step(2.0, 0.25) is False
    assert s.do_step(1.0, 0.25) is True


# ------------------------------------------------------------- Ctrl-C
def test_keyboard_interrupt_in_advance_leaves_the_instance_unchanged_and_propagates(make):
    s = make({"gain": 3.0})
    run(s, 3)
    before = snapshot(s)
    out_before = outputs(s)
    set_u(s, U_INTERRUPT)
    with pytest.raises(KeyboardInterrupt):
        s.do_step(0.75, 0.25)
    assert outputs(s) == out_before
    set_u(s, 1.0)
    assert snapshot(s) == before
    assert s.model.x == 3.0 * 0.75                             # the model itself restored
    assert s.do_step(0.75, 0.25) is True
    ref = make({"gain": 3.0})
    run(ref, 4)
    assert snapshot(s) == snapshot(ref)


def test_interrupted_step_then_restore_of_another_state(make):
    s = make()
    run(s, 2)
    saved = s._get_fmu_state()
    run(s, 2, t0=0.5)
    set_u(s, U_INTERRUPT)
    with pytest.raises(KeyboardInterrupt):
        s.do_step(1.0, 0.25)
    s._set_fmu_state(saved)
    assert s.model.x == 0.5 and s._time == 0.5


# ---------------------------------------------- calls that are errors by FMI 2.0
def test_wrong_variable_access_raises_fmu_error_and_sets_nothing(make):
    s = make()
    run(s, 2)
    before = snapshot(s)
    n_log = len(s.log_queue)
    cases = [
        lambda: s.set_real([vr(s, "y")], [5.0]),                         # an output
        lambda: s.set_real([vr(s, "u"), vr(s, "y")], [9.0, 5.0]),        # ... with a valid one
        lambda: s.set_real([vr(s, "gain")], [5.0]),                      # fixed parameter
        lambda: s.set_real([12345], [1.0]),                              # unknown reference
        lambda: s.get_real([12345]),
        lambda: s.get_real([vr(s, "steps")]),                            # type mismatch
        lambda: s.get_integer([vr(s, "y")]),
        lambda: s.set_integer([vr(s, "u")], [1]),
        lambda: s.set_boolean([vr(s, "u")], [True]),
        lambda: s.get_boolean([vr(s, "u")]),
        lambda: s.get_string([vr(s, "u")]),
        lambda: s.set_string([vr(s, "u")], ["x"]),
    ]
    for i, call in enumerate(cases):
        with pytest.raises(FmuError):
            call()
        assert snapshot(s) == before, i
    assert len(s.log_queue) == n_log                                     # the bridge logs
    with pytest.raises(FmuError, match="y is an output and cannot be set"):
        s.set_real([vr(s, "y")], [5.0])
    with pytest.raises(FmuError, match="parameter gain is fixed"):
        s.set_real([vr(s, "gain")], [5.0])
    with pytest.raises(FmuError, match="unknown value reference 12345"):
        s.get_real([vr(s, "y"), 12345])


def test_fast_paths_still_work(make):
    s = make()
    s.set_real([vr(s, "u"), vr(s, "speed")], [2.0, 3.0])
    assert s.get_real([vr(s, "u"), vr(s, "speed"), vr(s, "y")]) == [2.0, 3.0, 0.0]


def test_non_finite_start_time_raises(tmp_path):
    s = ToySlave(instance_name="t", resources=str(tmp_path))
    with pytest.raises(FmuError, match="startTime = nan s is not a finite number"):
        s.setup_experiment(math.nan)
    s.setup_experiment(1.5)
    assert s._time == 1.5


# ------------------------------------------------------------------- states
def test_state_round_trip_and_serialization_are_exact(make):
    s = make({"gain": 0.3})
    run(s, 7)
    saved = s._get_fmu_state()
    data = s._fmu_state_to_bytes(saved)
    run(s, 5, t0=7 * 0.25, u=-2.0)
    after = snapshot(s)
    s._set_fmu_state(saved)
    run(s, 5, t0=7 * 0.25, u=-2.0)
    assert snapshot(s) == after
    other = make({"gain": 0.3})
    other._set_fmu_state(other._fmu_state_from_bytes(data))
    run(other, 5, t0=7 * 0.25, u=-2.0)
    assert snapshot(other) == after


def test_a_state_restores_into_an_instance_with_other_parameters(make):
    s = make({"gain": 0.3})
    run(s, 3)
    saved = s._get_fmu_state()
    other = make({"gain": 5.0})
    other._set_fmu_state(saved)
    assert snapshot(other) == snapshot(s)
    assert other.model.gain == 0.3


def _corrupt(state, path, value):
    state = json.loads(json.dumps(state))
    *keys, last = path
    d = state
    for k in keys:
        d = d[k]
    if value is _DELETE:
        del d[last]
    else:
        d[last] = value
    return state


class _Deleted:
    """The marker of a field taken out of the state (its repr names the test case the
    same way in every process)."""

    def __repr__(self) -> str:
        return "<deleted>"


_DELETE = _Deleted()

CORRUPTIONS = [
    (("format",), "other-format-9", "not a state of an FMU of this project"),
    (("model_name",), "WindField", "belongs to FMU 'WindField'"),
    (("values", "y"), math.nan, "output y = nan is not finite"),
    (("values", "y"), "1.0", "y = '1.0' is not a Real"),
    (("values", "steps"), 2.5, "steps = 2.5 is not an Integer"),
    (("values", "y"), _DELETE, "missing: y"),
    (("values", "bogus"), 1.0, "unknown: bogus"),
    (("mode",), "flying", "mode 'flying' is not one of"),
    (("time",), math.nan, "time = nan is not a finite number"),
    (("start_time",), math.inf, "start_time = inf is not a finite number"),
    (("time",), -1.0, "time = -1.0 s is before start_time = 0.0 s"),
    (("model_params",), None, "mode 'step' without model parameters"),
    (("model_params", "gain"), -1.0, "parameter gain = -1.0 is out of range"),
    (("model_params", "gain"), 0.5, "differs from the value the model was built with"),
    (("model_params", "scale"), math.nan, "parameter scale = nan is not finite"),
    (("model_state", "x"), math.nan, "model state entry ['x'] = nan"),
    (("model_state", "x"), "abc", "not an Integrator state"),
    (("model_state", "n"), -4, "not an Integrator state"),
    (("model_state", "x"), 1e300, "implies output y = inf"),
    (("model_state",), _DELETE, "missing field(s) model_state"),
    (("config_errors",), "oops", "config_errors is not a list of strings"),
]


@pytest.mark.parametrize("path, value, message", CORRUPTIONS,
                         ids=[f"{'.'.join(p)}={v!r}"[:40] for p, v, _ in CORRUPTIONS])
def test_a_corrupt_state_is_rejected_and_changes_nothing(make, path, value, message):
    s = make({"scale": 1e10})
    run(s, 3)
    good = s._get_fmu_state()
    run(s, 2, t0=0.75)
    before = snapshot(s)
    model = s.model
    bad = _corrupt(good, path, value)
    with pytest.raises(FmuError, match=None) as info:
        s._set_fmu_state(bad)
    assert message in str(info.value), str(info.value)
    assert snapshot(s) == before
    assert s.model is model and s.do_step(1.25, 0.25) is True
    # the same state through bytes: deSerializeFMUstate itself fails, except for
    # what only the model can tell
    data = json.dumps(bad).encode()
    before = snapshot(s)
    if path[0] == "model_state" and value not in (math.nan, _DELETE):
        with pytest.raises(FmuError):
            s._set_fmu_state(s._fmu_state_from_bytes(data))
        assert snapshot(s) == before
    else:
        with pytest.raises(FmuError):
            s._fmu_state_from_bytes(data)


def test_a_state_the_model_rejects_in_a_fresh_model_changes_nothing(make):
    s = make({"scale": 7.5})
    run(s, 2)
    bad = _corrupt(_corrupt(s._get_fmu_state(), ("model_params", "scale"), 7.0),
                   ("values", "scale"), 7.0)
    other = make({"scale": 2.0})
    before = snapshot(other)
    with pytest.raises(FmuError, match="scale = 7.0 is out of range"):
        other._set_fmu_state(bad)
    assert snapshot(other) == before


GARBAGE_BYTES = [b"", b"garbage", b"\xff\xfe", b"[1, 2]", b"null",
                 b'{"format": "rendezvous-fmu-state-1"}',
                 b'{"format": "rendezvous-fmu-state-1", "model_name": "Toy"}']
NON_STATES = [None, 3, "x", [], {"format": "invalid"},
              {"format": STATE_FORMAT, "model_name": "Toy"}]


@pytest.mark.parametrize("load, value",
                         [("_fmu_state_from_bytes", data) for data in GARBAGE_BYTES]
                         + [("_set_fmu_state", state) for state in NON_STATES])
def test_garbage_bytes_and_non_state_objects_are_rejected_and_change_nothing(make, load,
                                                                             value):
    """Deserializing garbage bytes, or setting an object that is no saved state, is an
    FmuError and leaves the instance as it was."""
    s = make()
    run(s, 1)
    before = snapshot(s)
    with pytest.raises(FmuError):
        getattr(s, load)(value)
    assert snapshot(s) == before


def test_states_of_uninitialized_and_invalid_instances_round_trip(make, tmp_path):
    fresh = ToySlave(instance_name="t", resources=str(tmp_path))
    fresh.set_real([vr(fresh, "u")], [math.nan])     # inputs are checked where used
    saved = fresh._get_fmu_state()
    s = make()
    run(s, 1)
    s._set_fmu_state(s._fmu_state_from_bytes(s._fmu_state_to_bytes(saved)))
    assert s.model is None and s._mode == "instantiated"
    invalid = make({"gain": -1.0})
    saved = invalid._get_fmu_state()
    s._set_fmu_state(saved)
    assert s.do_step(0.0, 0.25) is False


def test_the_step_plans_input_check_is_the_registered_ranges():
    """first_failure's generated input check passes exactly when every bounded input passes
    _Meta.check and the unbounded ones are finite, for values on, inside and outside
    every kind of bound (those of the CheckedStep test FMU), non-finite ones included."""
    from checked_step_fmu import CheckedStepSlave

    s = CheckedStepSlave(instance_name="b", resources="", visible=False)
    plan = fmi_slave_base._StepPlan(s)
    specials = [math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, -5e-324, 1.0, -1.0, 2.0,
                3.0, 3.0000000000000004, 1.0000000000000002, -1.0000000000000002, 0.5, 1e308]
    names = tuple(s._input_names)
    assert {"free", "pos", "band", "open_band", "cap"} <= set(names)
    count = 0
    for name in names:
        for v in specials:
            values = dict(s._values, **{name: v})
            inputs = plan.read_inputs(values)
            ok = plan.first_failure(inputs, 0.0, 0.125, 0.0) == fmi_slave_base._PASSED
            meta = s._meta[name]
            want = math.isfinite(v) if meta.min is None and meta.max is None \
                else meta.check(v) is None
            assert ok is want, (name, v)
            assert inputs == {n: values[n] for n in names} or math.isnan(v)
            count += 1
    assert count == len(names) * len(specials)
