"""The Real values kept in C by the FMI 2.0 binary (docs/fmu-binary.md, "The Real
values in C"): once an instance has stepped, fmi2GetReal and fmi2SetReal of inputs
run no Python, the inputs go to the slave with the next doStep and the outputs come
back with it; every other call hands the inputs set in C to the slave first.  What
the host sees must be what the bridge's Python path gives: the values, the statuses
and the messages.

Through fmpy in this process (the FMU runs in this interpreter, so a profile hook
sees every Python call the binary makes)."""

from __future__ import annotations

import math

import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy.fmi1 import FMICallException  # noqa: E402
from fmu_support import FMI_DISCARD, FMI_ERROR, PythonCalls  # noqa: E402

from plant_models.wind import WindProfile  # noqa: E402

WIND = {"n_points": 2, "east_bp_1": 0.0, "east_bp_2": 1000.0, "wind_north_bp_1": 2.0,
        "wind_north_bp_2": 6.0, "wind_east_bp_1": -1.0, "wind_east_bp_2": 3.0,
        "uniform_north": 0.5, "uniform_east": 0.25}
H = 1.0 / 80.0
#: the Python functions a doStep that passes its checks runs, call by call: the
#: base's step, called by the binary (every check, then the step around the FMU
#: script's advance; the step plan's generated first_failure and store_outputs
#: beside them are not in these files), and nothing of the bridge
ROUTE_FILES = ("rendezvous_fmi_bridge.py", "rendezvous_fmu_base.py", "_fmu.py")
HOT_STEP = ["step", "advance"]


def expected_wind(north, east):
    profile = WindProfile(east_breakpoints=[0.0, 1000.0], north_values=[2.0, 6.0],
                          east_values=[-1.0, 3.0], uniform_north=0.5, uniform_east=0.25)
    return list(profile.at(north, east))


@pytest.fixture
def wind(fmus, open_instances):
    """A WindField instance in step mode that has stepped once (the buffer is on)."""
    inst = open_instances(fmus["WindField"])
    inst.initialize(params=WIND, inputs={"north": 0.0, "east": 250.0})
    inst.step(0.0, H)
    return inst


def error_texts(inst, since):
    return [m for s, _, m in inst.messages[since:] if s == FMI_ERROR]


def test_get_and_set_of_a_stepped_instance_run_no_python(wind):
    vr = wind.fmu.vr
    with PythonCalls() as calls:
        out = wind.slave.getReal([vr["wind_north"], vr["wind_east"]])
        wind.slave.setReal([vr["north"], vr["east"]], [10.0, 500.0])
        ins = wind.slave.getReal([vr["north"], vr["east"], vr["uniform_north"]])
    assert calls.names == []
    assert list(out) == expected_wind(0.0, 250.0)
    assert list(ins) == [10.0, 500.0, 0.5]
    with PythonCalls(ROUTE_FILES) as calls:
        wind.step(H, H)
    # the one route of a doStep (docs/fmu-binary.md, "One doStep"): the base's step
    # (every check), the script's advance
    assert calls.names == HOT_STEP


def test_get_after_set_returns_the_set_input_and_the_outputs_of_the_last_step(wind):
    """FMI 2.0: an input reads back as set; outputs change only with doStep."""
    vr = wind.fmu.vr
    wind.slave.setReal([vr["east"]], [750.0])
    assert wind.get(["east", "north"]) == [750.0, 0.0]
    assert wind.get(["wind_north", "wind_east"]) == expected_wind(0.0, 250.0)
    wind.slave.setReal([vr["east"], vr["east"]], [600.0, 800.0])   # the last one wins
    assert wind.get(["east"]) == [800.0]
    wind.step(H, H)
    assert wind.get(["wind_north", "wind_east"]) == expected_wind(0.0, 800.0)
    for k in range(2, 40):          # many steps: the values follow each step's inputs
        wind.set(north=float(k), east=25.0 * k)
        wind.step(k * H, H)
        assert wind.get(["wind_north", "wind_east", "north", "east"]) == \
            expected_wind(float(k), 25.0 * k) + [float(k), 25.0 * k]
    assert wind.errors() == []


def test_signed_zero_nan_and_extremes_pass_the_buffer_bit_for_bit(wind):
    vr = wind.fmu.vr
    for value in (-0.0, 5e-324, 1.7976931348623157e308, -math.inf):
        wind.slave.setReal([vr["north"]], [value])
        got = wind.get(["north"])[0]
        assert got == value and math.copysign(1.0, got) == math.copysign(1.0, value)
    wind.slave.setReal([vr["north"]], [math.nan])
    assert math.isnan(wind.get(["north"])[0])


@pytest.mark.parametrize("case", ["output", "output with an input", "fixed parameter",
                                  "unknown reference", "integer reference"])
def test_a_set_the_buffer_cannot_take_is_the_slaves_error_and_sets_nothing(wind, case):
    vr = wind.fmu.vr
    wind.slave.setReal([vr["north"]], [7.0])       # buffered before the bad call
    calls = {
        "output": ([vr["wind_north"]], [5.0], "wind_north is an output and cannot be set"),
        "output with an input": ([vr["east"], vr["wind_east"]], [9.0, 5.0],
                                 "wind_east is an output and cannot be set"),
        "fixed parameter": ([vr["uniform_north"]], [5.0],
                            "parameter uniform_north is fixed and cannot be changed"),
        "unknown reference": ([12345], [1.0], "unknown value reference 12345"),
        "integer reference": ([vr["n_points"]], [1.0],
                              "variable n_points (value reference "),
    }
    refs, values, text = calls[case]
    n = len(wind.messages)
    with pytest.raises(FMICallException) as exc:
        wind.slave.setReal(refs, values)
    assert exc.value.status == FMI_ERROR
    errors = error_texts(wind, n)
    assert len(errors) == 1 and errors[0].startswith("fmi2SetReal: setReal: ") and text in errors[0]
    assert wind.get(["north", "east", "wind_east", "uniform_north"]) == \
        [7.0, 250.0, expected_wind(0.0, 250.0)[1], 0.5]
    wind.step(H, H)                  # and the instance goes on, with the input set before
    assert wind.get(["wind_north", "wind_east"]) == expected_wind(7.0, 250.0)


@pytest.mark.parametrize("refs, text", [([12345], "unknown value reference 12345"),
                                        (["n_points"], "is of type integer, not real")])
def test_a_get_the_buffer_cannot_serve_is_the_slaves_error(wind, refs, text):
    refs = [wind.fmu.vr[r] if isinstance(r, str) else r for r in refs]
    n = len(wind.messages)
    with pytest.raises(FMICallException) as exc:
        wind.slave.getReal([wind.fmu.vr["wind_north"]] + refs)
    assert exc.value.status == FMI_ERROR
    errors = error_texts(wind, n)
    assert len(errors) == 1 and errors[0].startswith("fmi2GetReal: getReal: ") and text in errors[0]
    assert wind.get(["wind_north"]) == expected_wind(0.0, 250.0)[:1]


def test_a_non_finite_input_set_in_c_is_rejected_by_the_step_naming_it(wind):
    vr = wind.fmu.vr
    wind.slave.setReal([vr["east"]], [math.inf])
    n = len(wind.messages)
    with pytest.raises(FMICallException) as exc:
        wind.step(H, H)
    assert exc.value.status == FMI_DISCARD
    text = " ".join(error_texts(wind, n))
    assert "input east = inf" in text and "is not finite" in text and "rejected" in text
    assert wind.get(["wind_north", "wind_east", "east"]) == expected_wind(0.0, 250.0) + [math.inf]
    wind.set(east=500.0)            # fixed: the retry from the same time goes through
    wind.step(H, H)
    assert wind.get(["wind_north", "wind_east"]) == expected_wind(0.0, 500.0)


def test_after_terminate_a_set_is_refused_and_gets_keep_the_last_values(wind):
    wind.set(east=400.0)
    wind.slave.terminate()
    n = len(wind.messages)
    with pytest.raises(FMICallException) as exc:
        wind.set(east=900.0)
    assert exc.value.status == FMI_ERROR
    assert error_texts(wind, n) == ["fmi2SetReal is not allowed in state 'terminated'; call ignored"]
    assert wind.get(["east", "wind_north"]) == [400.0, expected_wind(0.0, 250.0)[0]]
    with pytest.raises(FMICallException):
        wind.step(H, H)
    assert "fmi2DoStep is not allowed in state 'terminated'; call ignored" in error_texts(wind, n)


def test_inputs_set_in_c_are_in_the_fmu_state_and_a_restored_state_is_read_back(wind):
    wind.set(north=3.0, east=300.0)             # in C only, until the next call
    saved = wind.slave.getFMUstate()
    wind.set(north=4.0, east=400.0)
    wind.step(H, H)
    assert wind.get(["wind_north", "wind_east"]) == expected_wind(4.0, 400.0)
    wind.slave.setFMUstate(saved)
    assert wind.get(["north", "east"]) == [3.0, 300.0]
    assert wind.get(["wind_north", "wind_east"]) == expected_wind(0.0, 250.0)
    wind.step(H, H)                            # the restored inputs are the ones used
    assert wind.get(["wind_north", "wind_east"]) == expected_wind(3.0, 300.0)
    blob = wind.slave.serializeFMUstate(saved)
    wind.slave.freeFMUstate(saved)
    restored = wind.slave.deSerializeFMUstate(blob)
    wind.set(east=999.0)
    wind.slave.setFMUstate(restored)
    assert wind.get(["east"]) == [300.0]
    wind.slave.freeFMUstate(restored)


def test_each_step_sees_every_input_as_last_set_in_c(wind):
    """The inputs handed to each step (the binary's one dict, only the inputs set to
    new values written into it) are every input as last set: one set alone, a set to
    the same value, a set followed by a call that hands it to the slave first."""
    vr = wind.fmu.vr
    clock = H
    for sets, flush, want in [({"east": 600.0}, False, (0.0, 600.0)),
                              ({"north": 10.0}, False, (10.0, 600.0)),
                              ({"north": 10.0, "east": 600.0}, False, (10.0, 600.0)),
                              ({"east": 900.0}, True, (10.0, 900.0)),
                              ({"north": -0.0}, False, (-0.0, 900.0)),
                              ({"north": 0.0, "east": 100.0}, True, (0.0, 100.0))]:
        wind.set(**sets)
        if flush:       # an Integer parameter: the bridge's getter, after the inputs
            assert list(wind.slave.getInteger([vr["n_points"]])) == [2]
        wind.step(clock, H)
        clock += H
        assert wind.get(["north", "east"]) == list(want), sets
        assert wind.get(["wind_north", "wind_east"]) == expected_wind(*want), sets
    assert error_texts(wind, 0) == []


def test_reset_drops_the_buffer_and_starts_from_the_start_values(wind):
    wind.set(east=600.0)
    wind.step(H, H)
    wind.slave.reset()
    assert wind.get(["east", "north", "wind_north", "uniform_north"]) == [0.0, 0.0, 0.0, 0.0]
    wind.initialize(params=WIND, inputs={"north": 1.0, "east": 100.0})
    assert wind.get(["wind_north", "wind_east"]) == expected_wind(1.0, 100.0)
    wind.step(0.0, H)
    wind.set(east=200.0)
    wind.step(H, H)
    assert wind.get(["wind_north", "wind_east"]) == expected_wind(1.0, 200.0)


def test_two_instances_keep_their_own_buffers(fmus, open_instances):
    a, b = open_instances(fmus["WindField"], "a"), open_instances(fmus["WindField"], "b")
    for inst, east in ((a, 100.0), (b, 900.0)):
        inst.initialize(params=WIND, inputs={"north": 0.0, "east": east})
        inst.step(0.0, H)
    a.set(east=150.0)
    b.set(east=850.0)
    a.step(H, H)
    b.step(H, H)
    assert a.get(["wind_north", "east"]) == [expected_wind(0.0, 150.0)[0], 150.0]
    assert b.get(["wind_north", "east"]) == [expected_wind(0.0, 850.0)[0], 850.0]


def test_an_instance_with_bad_parameters_discards_every_step_with_the_buffer(fmus, open_instances):
    inst = open_instances(fmus["WindField"])
    bad = dict(WIND, east_bp_2=-5.0)
    inst.initialize(params=bad, inputs={"north": 0.0, "east": 0.0})
    for k in range(3):
        n = len(inst.messages)
        with pytest.raises(FMICallException) as exc:
            inst.step(k * H, H)
        assert exc.value.status == FMI_DISCARD
        assert any("east_bp_2" in m for m in error_texts(inst, n))
        inst.set(east=float(k))
        assert inst.get(["east", "wind_north"]) == [float(k), 0.0]


def _same(a, b):
    return len(a) == len(b) and all(x == y or (math.isnan(x) and math.isnan(y))
                                    for x, y in zip(a, b))


@pytest.mark.parametrize("name", ["PointMassAircraft", "WindField", "FlightPlan",
                                  "RendezvousGuidance", "Datalink"])
def test_the_buffer_holds_what_the_slave_holds_for_every_variable(fmus, open_instances, name):
    """Every Real variable and Integer output read from C after a step (from the
    start values: OK or discard, the instance stays in step mode) equals what the
    bridge's Python path reads once terminate has ended the buffer."""
    fmu = fmus[name]
    inst = open_instances(fmu)
    inst.initialize()
    try:
        inst.step(0.0, H)
    except FMICallException as exc:
        assert exc.status == FMI_DISCARD
    reals = [v.valueReference for v in fmu.md.modelVariables if v.type == "Real"]
    ints = [v.valueReference for v in fmu.md.modelVariables
            if v.type == "Integer" and v.causality == "output"]
    with PythonCalls() as calls:
        from_c = list(inst.slave.getReal(reals))
        ints_c = list(inst.slave.getInteger(ints)) if ints else []
    assert calls.names == []
    inst.slave.terminate()
    with PythonCalls() as calls:
        from_python = list(inst.slave.getReal(reals))
        ints_python = list(inst.slave.getInteger(ints)) if ints else []
    assert "get_real" in calls.names
    assert _same(from_c, from_python) and ints_c == ints_python
