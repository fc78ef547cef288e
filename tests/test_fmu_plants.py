"""The three plant FMUs (PointMassAircraft, WindField, FlightPlan) through fmpy.

The FMUs are built once per session into a temporary directory (fixtures in
conftest.py, helpers in fmu_support.py, shared with test_fmu_guidance.py).  The
crash-prone error cases and the clean-environment run happen in subprocesses,
so the test process itself proves nothing about survival; the subprocess's
exit code does.
"""

from __future__ import annotations

import math
import random
import shutil
import sys
import zipfile
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402
from fmu_support import (FMI_DISCARD, FMI_ERROR, POINT_MASS_PORTS, assert_close,  # noqa: E402
                         run_actions)

from fmus.build import complete_model_description, BuildError  # noqa: E402
from plant_models import FlightPlan, PointMassAircraft, Segment, WindProfile  # noqa: E402

NAMES = ("PointMassAircraft", "WindField", "FlightPlan")

AIRCRAFT_OUTPUTS = ["north", "east", "v_north", "v_east", "heading", "airspeed", "groundspeed",
                    "turn_rate", "accel"]


# ------------------------------------------------------------------ model description
@pytest.mark.parametrize("name", NAMES)
def test_validate_fmu_reports_no_problem(fmus, name):
    assert validate_fmu(str(fmus[name].path)) == []


@pytest.mark.parametrize("name", NAMES)
def test_model_description_is_complete(fmus, name):
    md = fmus[name].md
    assert md.coSimulation.canGetAndSetFMUstate
    assert md.coSimulation.canSerializeFMUstate
    unit_names = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in unit_names, v.name
        if v.causality in ("parameter", "input"):
            assert v.start is not None, v.name
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.outputs} == outputs
    assert {u.variable.name for u in md.initialUnknowns} == outputs


def test_aircraft_interface(fmus):
    v = fmus["PointMassAircraft"].vars
    expected = {
        **POINT_MASS_PORTS,
        "initial_airspeed": ("parameter", "m/s"), "turn_rate_max": ("parameter", "rad/s"),
        "accel_max": ("parameter", "m/s2"), "turn_rate_tau": ("parameter", "s"),
    }
    for name, (causality, unit) in expected.items():
        assert (v[name].causality, v[name].unit) == (causality, unit), name
    # start values round-trip exactly
    assert float(v["turn_rate_max"].start) == math.radians(2.0)


def test_wind_and_plan_tables_are_parameters(fmus):
    w = fmus["WindField"].vars
    assert w["n_points"].type == "Integer" and w["n_points"].causality == "parameter"
    assert w["east_bp_32"].unit == "m" and w["wind_north_bp_1"].unit == "m/s"
    p = fmus["FlightPlan"].vars
    assert p["n_segments"].type == "Integer"
    assert p["seg_32_turn_rate"].unit == "rad/s" and p["seg_1_start"].unit == "s"
    assert {n for n, x in p.items() if x.causality == "output"} == {"heading_rate_cmd", "acceleration_cmd"}


def test_complete_model_description_rejects_missing_unit_and_description():
    xml = b"""<?xml version="1.0"?>
    <fmiModelDescription fmiVersion="2.0" modelName="X" guid="g">
      <CoSimulation modelIdentifier="X"/>
      <ModelVariables>
        <ScalarVariable name="a" valueReference="0" causality="output"><Real/></ScalarVariable>
        <ScalarVariable name="b" valueReference="1" causality="input" description="b"><Real unit="m"/></ScalarVariable>
      </ModelVariables>
      <ModelStructure/>
    </fmiModelDescription>"""
    with pytest.raises(BuildError) as exc:
        complete_model_description(xml)
    msg = str(exc.value)
    assert "a: no description" in msg and "a: Real without unit" in msg
    assert "b: input without start value" in msg


def test_fmus_bundle_only_their_own_code(fmus):
    for name in NAMES:
        with zipfile.ZipFile(fmus[name].path) as zf:
            files = set(zf.namelist())
        assert "resources/rendezvous_fmu_base.py" in files
        assert "resources/plant_models/point_mass.py" in files
        assert not any("__pycache__" in f for f in files)
        assert not any(f.startswith("resources/cosim/") for f in files)


# ------------------------------------------------------------- FMU equals plain model
AIRCRAFT_PARAMS = dict(initial_north=1000.0, initial_east=-2500.0, initial_heading=2.5,
                       initial_airspeed=200.0, turn_rate_max=0.03, accel_max=0.5,
                       airspeed_min=185.0, airspeed_max=240.0, turn_rate_tau=1.5, accel_tau=2.0)


def _plain_aircraft(p, wind_north=0.0, wind_east=0.0):
    return PointMassAircraft(
        north=p["initial_north"], east=p["initial_east"], heading=p["initial_heading"],
        airspeed=p["initial_airspeed"], turn_rate_max=p["turn_rate_max"], accel_max=p["accel_max"],
        airspeed_min=p["airspeed_min"], airspeed_max=p["airspeed_max"],
        turn_rate_tau=p["turn_rate_tau"], accel_tau=p["accel_tau"],
        wind_north=wind_north, wind_east=wind_east)


def _aircraft_inputs(rng):
    return dict(heading_rate_cmd=rng.uniform(-0.05, 0.05), acceleration_cmd=rng.uniform(-1.0, 1.0),
                wind_north=rng.uniform(-20, 20), wind_east=rng.uniform(-20, 20))


def test_aircraft_fmu_matches_plain_model_over_1000_steps(fmus, open_instances):
    inst = open_instances(fmus["PointMassAircraft"])
    inst.initialize(AIRCRAFT_PARAMS, {"wind_north": 3.0, "wind_east": -4.0})
    plain = _plain_aircraft(AIRCRAFT_PARAMS, 3.0, -4.0)
    out0 = plain.outputs()
    assert_close(inst.get(AIRCRAFT_OUTPUTS), [out0[k] for k in AIRCRAFT_OUTPUTS], what="t=0")
    rng = random.Random(1)
    h = 0.25
    max_err = 0.0
    for k in range(1000):
        u = _aircraft_inputs(rng)
        inst.set(**u)
        inst.step(k * h, h)
        plain.step(u["heading_rate_cmd"], u["acceleration_cmd"], u["wind_north"], u["wind_east"], h)
        ref = plain.outputs()
        got = inst.get(AIRCRAFT_OUTPUTS)
        assert_close(got, [ref[n] for n in AIRCRAFT_OUTPUTS], what=f"step {k}")
        max_err = max(max_err, max(abs(a - ref[n]) for a, n in zip(got, AIRCRAFT_OUTPUTS)))
    assert max_err <= 1e-12
    assert inst.errors() == []


WIND_TABLE = dict(east_breakpoints=[-5000.0, 0.0, 2000.0, 6000.0],
                  north_values=[15.0, -10.0, 5.0, 0.0], east_values=[1.0, 2.0, -3.0, 0.5],
                  uniform_north=2.0, uniform_east=-1.0)


def _wind_params(table):
    p = {"n_points": len(table["east_breakpoints"]),
         "uniform_north": table["uniform_north"], "uniform_east": table["uniform_east"]}
    for i, (x, n, e) in enumerate(zip(table["east_breakpoints"], table["north_values"],
                                      table["east_values"]), start=1):
        p[f"east_bp_{i}"] = x
        p[f"wind_north_bp_{i}"] = n
        p[f"wind_east_bp_{i}"] = e
    return p


def test_wind_fmu_matches_plain_model_over_1000_steps(fmus, open_instances):
    inst = open_instances(fmus["WindField"])
    inst.initialize(_wind_params(WIND_TABLE), {"north": 0.0, "east": -7000.0})
    plain = WindProfile(**WIND_TABLE)
    assert inst.get(["wind_north", "wind_east"]) == list(plain.at(0.0, -7000.0))
    h = 0.5
    for k in range(1000):
        pos = (100.0 * k, -7000.0 + 14.0 * k)  # sweeps across the whole table and beyond
        inst.set(north=pos[0], east=pos[1])
        inst.step(k * h, h)
        assert_close(inst.get(["wind_north", "wind_east"]), plain.at(*pos), what=f"step {k}")
    assert inst.errors() == []


PLAN_SEGMENTS = [Segment(20.0, 90.0, 0.02, 0.0), Segment(110.0, 30.0, -0.03, 0.3),
                 Segment(300.0, 50.5, 0.0, -0.4), Segment(0.0, 5.0, 0.01, 0.1)]


def _plan_params(segments):
    p = {"n_segments": len(segments)}
    for i, s in enumerate(segments, start=1):
        p.update({f"seg_{i}_start": s.start, f"seg_{i}_duration": s.duration,
                  f"seg_{i}_turn_rate": s.turn_rate, f"seg_{i}_accel": s.accel})
    return p


def test_flight_plan_fmu_matches_plain_model_over_1000_steps(fmus, open_instances):
    inst = open_instances(fmus["FlightPlan"])
    inst.initialize(_plan_params(PLAN_SEGMENTS))
    plain = FlightPlan(PLAN_SEGMENTS)
    names = ["heading_rate_cmd", "acceleration_cmd"]
    assert inst.get(names) == list(plain.commands(0.0))
    h = 0.5
    seen = set()
    for k in range(1000):
        inst.step(k * h, h)
        ref = plain.commands(k * h + h)  # outputs after doStep(t, h) are the commands at t + h
        seen.add(ref)
        assert_close(inst.get(names), ref, what=f"step {k}")
    assert len(seen) == 5  # every segment and the gaps were exercised
    assert inst.errors() == []


def test_flight_plan_initial_outputs_use_start_time(fmus, open_instances):
    inst = open_instances(fmus["FlightPlan"])
    inst.initialize(_plan_params(PLAN_SEGMENTS), start=115.0)
    assert inst.get(["heading_rate_cmd", "acceleration_cmd"]) == [-0.03, 0.3]


# -------------------------------------------------------------- state and reset
def _drive(inst, name, k0, n, h=0.5, seed=0):
    """Run n steps from step index k0; return the list of outputs after each."""
    rng = random.Random(seed)
    rows = []
    for k in range(k0, k0 + n):
        if name == "PointMassAircraft":
            inst.set(**_aircraft_inputs(rng))
            outs = AIRCRAFT_OUTPUTS
        elif name == "WindField":
            inst.set(north=rng.uniform(-1e4, 1e4), east=rng.uniform(-8000, 8000))
            outs = ["wind_north", "wind_east"]
        else:
            outs = ["heading_rate_cmd", "acceleration_cmd"]
        inst.step(k * h, h)
        rows.append(inst.get(outs))
    return rows


def _setup(name):
    if name == "PointMassAircraft":
        return AIRCRAFT_PARAMS
    if name == "WindField":
        return _wind_params(WIND_TABLE)
    return _plan_params(PLAN_SEGMENTS)


@pytest.mark.parametrize("name", NAMES)
def test_save_at_100s_restore_gives_bit_identical_run(fmus, open_instances, name):
    inst = open_instances(fmus[name])
    inst.initialize(_setup(name))
    h = 0.5
    _drive(inst, name, 0, 200, h, seed=1)  # to t = 100 s
    state = inst.slave.getFMUstate()
    serialized = inst.slave.serializeFMUstate(state)
    first = _drive(inst, name, 200, 300, h, seed=2)
    inst.slave.setFMUstate(state)
    second = _drive(inst, name, 200, 300, h, seed=2)
    assert first == second
    # the serialized state restores another instance to the same point
    other = open_instances(fmus[name], "other")
    other.initialize()  # default parameters: the state must carry everything
    restored = other.slave.deSerializeFMUstate(serialized)
    other.slave.setFMUstate(restored)
    third = _drive(other, name, 200, 300, h, seed=2)
    assert third == first
    inst.slave.freeFMUstate(state)
    other.slave.freeFMUstate(restored)
    assert inst.errors() == [] and other.errors() == []


def test_aircraft_state_includes_lag_states(fmus, open_instances):
    """Outputs alone do not determine the future (lags, last wind): restoring
    only the outputs would diverge, the FMU state does not."""
    inst = open_instances(fmus["PointMassAircraft"])
    params = dict(AIRCRAFT_PARAMS, accel_tau=5.0, initial_airspeed=239.9)
    inst.initialize(params)
    inst.set(acceleration_cmd=0.5)
    for k in range(40):  # reaches airspeed_max: realized accel 0 while the lag keeps integrating
        inst.step(k * 0.5, 0.5)
    state = inst.slave.getFMUstate()
    inst.set(acceleration_cmd=-0.5)
    ref = []
    for k in range(40, 60):
        inst.step(k * 0.5, 0.5)
        ref.append(inst.get(["airspeed", "accel"]))
    inst.slave.setFMUstate(state)
    inst.set(acceleration_cmd=-0.5)
    again = []
    for k in range(40, 60):
        inst.step(k * 0.5, 0.5)
        again.append(inst.get(["airspeed", "accel"]))
    assert again == ref
    # the lag state was saturated away from the output: a fresh model started
    # from the restored outputs would respond differently
    fresh = _plain_aircraft(dict(params, initial_airspeed=240.0))
    fresh.step(0.0, -0.5, 0.0, 0.0, 0.5)
    assert fresh.airspeed != ref[0][0]
    inst.slave.freeFMUstate(state)


@pytest.mark.parametrize("name", NAMES)
def test_reset_then_second_run_is_identical(fmus, open_instances, name):
    inst = open_instances(fmus[name])
    inst.initialize(_setup(name))
    first = _drive(inst, name, 0, 150, seed=3)
    inst.slave.reset()
    inst.initialize(_setup(name))
    second = _drive(inst, name, 0, 150, seed=3)
    assert first == second
    assert inst.errors() == []


def test_reset_restores_default_parameters(fmus, open_instances):
    inst = open_instances(fmus["PointMassAircraft"])
    inst.initialize(AIRCRAFT_PARAMS)
    inst.step(0.0, 1.0)
    inst.slave.reset()
    inst.initialize()
    default = PointMassAircraft().outputs()
    assert inst.get(AIRCRAFT_OUTPUTS) == [default[n] for n in AIRCRAFT_OUTPUTS]


def test_two_aircraft_instances_are_independent(fmus, open_instances):
    a = open_instances(fmus["PointMassAircraft"], "receiver")
    b = open_instances(fmus["PointMassAircraft"], "tanker")
    pa = AIRCRAFT_PARAMS
    pb = dict(initial_north=-3000.0, initial_east=500.0, initial_heading=-1.0, initial_airspeed=230.0,
              turn_rate_max=0.02, accel_max=0.3, airspeed_min=190.0, airspeed_max=235.0,
              turn_rate_tau=0.0, accel_tau=0.7)
    a.initialize(pa)
    b.initialize(pb)
    ra, rb = _plain_aircraft(pa), _plain_aircraft(pb)
    rng = random.Random(5)
    for k in range(300):
        ua, ub = _aircraft_inputs(rng), _aircraft_inputs(rng)
        a.set(**ua)
        b.set(**ub)
        a.step(k * 0.2, 0.2)
        b.step(k * 0.2, 0.2)
        ra.step(ua["heading_rate_cmd"], ua["acceleration_cmd"], ua["wind_north"], ua["wind_east"], 0.2)
        rb.step(ub["heading_rate_cmd"], ub["acceleration_cmd"], ub["wind_north"], ub["wind_east"], 0.2)
    oa, ob = ra.outputs(), rb.outputs()
    assert a.get(AIRCRAFT_OUTPUTS) == [oa[n] for n in AIRCRAFT_OUTPUTS]
    assert b.get(AIRCRAFT_OUTPUTS) == [ob[n] for n in AIRCRAFT_OUTPUTS]
    # an error in one instance leaves the other untouched
    a.set(wind_north=float("nan"))
    with pytest.raises(FMICallException):
        a.step(300 * 0.2, 0.2)
    b.step(300 * 0.2, 0.2)
    assert b.errors() == [] and a.errors()


def _closed_loop_plain(n, h, p, table, segments):
    plan = FlightPlan(segments)
    field = WindProfile(**table)
    ac0 = _plain_aircraft(p)
    wn, we = field.at(ac0.north, ac0.east)
    ac = _plain_aircraft(p, wn, we)
    cmd = plan.commands(0.0)
    rows = []
    for k in range(n):
        t = k * h
        ac.step(cmd[0], cmd[1], wn, we, h)
        cmd = plan.commands(t + h)
        wn, we = field.at(ac.north, ac.east)
        o = ac.outputs()
        rows.append([o[x] for x in AIRCRAFT_OUTPUTS] + [wn, we] + list(cmd))
    return rows


def test_three_fmus_in_one_process_closed_loop(fmus, open_instances):
    """Flight plan -> aircraft <- wind field(aircraft position): the coupled
    FMUs reproduce the same loop written with the plain classes."""
    p = dict(AIRCRAFT_PARAMS, initial_east=-6000.0, initial_heading=math.pi / 2)
    plan = open_instances(fmus["FlightPlan"], "plan")
    field = open_instances(fmus["WindField"], "wind")
    ac = open_instances(fmus["PointMassAircraft"], "tanker")
    plan.initialize(_plan_params(PLAN_SEGMENTS))
    field.initialize(_wind_params(WIND_TABLE), {"north": p["initial_north"], "east": p["initial_east"]})
    wn, we = field.get(["wind_north", "wind_east"])
    ac.initialize(p, {"wind_north": wn, "wind_east": we})
    n, h = 800, 0.5
    rows = []
    for k in range(n):
        t = k * h
        r, a = plan.get(["heading_rate_cmd", "acceleration_cmd"])
        wn, we = field.get(["wind_north", "wind_east"])
        ac.set(heading_rate_cmd=r, acceleration_cmd=a, wind_north=wn, wind_east=we)
        plan.step(t, h)
        ac.step(t, h)
        north, east = ac.get(["north", "east"])
        field.set(north=north, east=east)
        field.step(t, h)
        rows.append(ac.get(AIRCRAFT_OUTPUTS) + field.get(["wind_north", "wind_east"])
                    + plan.get(["heading_rate_cmd", "acceleration_cmd"]))
    ref = _closed_loop_plain(n, h, p, WIND_TABLE, PLAN_SEGMENTS)
    for k, (got, want) in enumerate(zip(rows, ref)):
        assert_close(got, want, what=f"step {k}")
    assert rows[-1][1] > 0.0  # flew east across the wind table


def _lifecycle(fmu, params, inputs, outputs, n_bad_steps=2):
    """Load, initialize with (bad) values, try to step twice, read outputs,
    then terminate and free (the sequence that crashes a host after fatal errors)."""
    acts = [["load", "x", str(fmu.path), fmu.dir], ["init", "x"], ["set", "x", params],
            ["set", "x", inputs], ["exit", "x"], ["get", "x", outputs]]
    acts += [["step", "x", float(k), 1.0] for k in range(n_bad_steps)]
    acts += [["get", "x", outputs], ["terminate", "x"], ["free", "x"]]
    return acts


BAD_PARAMETER_CASES = [
    ("PointMassAircraft", {"initial_airspeed": -5.0},
     "parameter initial_airspeed = -5.0 m/s is out of range; allowed range is > 0 m/s"),
    ("PointMassAircraft", {"turn_rate_max": 0.0},
     "parameter turn_rate_max = 0.0 rad/s is out of range; allowed range is > 0 rad/s"),
    ("PointMassAircraft", {"accel_max": -0.1},
     "parameter accel_max = -0.1 m/s2 is out of range; allowed range is > 0 m/s2"),
    ("PointMassAircraft", {"turn_rate_tau": float("nan")},
     "parameter turn_rate_tau = nan is not finite; allowed range is >= 0 s"),
    ("PointMassAircraft", {"initial_airspeed": 250.0},
     "parameter initial_airspeed = 250.0 m/s is out of range; allowed range is [182.88, 243.84] m/s"),
    ("PointMassAircraft", {"airspeed_min": 243.84},
     "parameter airspeed_max = 243.84 m/s is out of range; allowed range is > airspeed_min = 243.84 m/s"),
    ("WindField", {"n_points": 3, "east_bp_1": 0.0, "east_bp_2": 1000.0, "east_bp_3": 1000.0},
     "parameter east_bp_3 = 1000.0 m is out of range; allowed range is > east_bp_2 = 1000.0 m"),
    ("WindField", {"n_points": 33},
     "parameter n_points = 33 is out of range; allowed range is [0, 32]"),
    ("FlightPlan", {"n_segments": 2, "seg_1_start": 0.0, "seg_1_duration": 60.0,
                    "seg_2_start": 50.0, "seg_2_duration": 10.0},
     "parameter seg_2_start = 50.0 s is out of range; allowed range is >= 60.0 s, the end of segment 1"),
    ("FlightPlan", {"n_segments": 1, "seg_1_duration": 0.0},
     "parameter seg_1_duration = 0.0 s is out of range; allowed range is > 0 s"),
]

OUTPUTS = {"PointMassAircraft": AIRCRAFT_OUTPUTS, "WindField": ["wind_north", "wind_east"],
           "FlightPlan": ["heading_rate_cmd", "acceleration_cmd"]}


@pytest.mark.parametrize("name, params, expected", BAD_PARAMETER_CASES,
                         ids=[f"{c[0]}-{'-'.join(c[1])}" for c in BAD_PARAMETER_CASES])
def test_bad_parameter_logs_and_rejects_steps_and_host_survives(fmus, runner, name, params, expected):
    out = run_actions(runner, _lifecycle(fmus[name], params, {}, OUTPUTS[name]))
    res = {i: r for i, r in enumerate(out["results"])}
    assert res[4]["op"] == "exit" and res[4]["status"] == "ok"  # pythonfmu cannot fail it without a fatal
    steps = [r for r in out["results"] if r["op"] == "step"]
    assert [r["status"] for r in steps] == [FMI_DISCARD, FMI_DISCARD]
    before, after = res[5]["value"], out["results"][-3]["value"]
    assert before == after and all(math.isfinite(v) for v in after)
    errors = [m for s, m in out["messages"] if s == FMI_ERROR]
    assert any(expected in m for m in errors), errors
    assert [r["status"] for r in out["results"][-2:]] == ["ok", "ok"]  # terminate, freeInstance


@pytest.mark.parametrize("name, inputs, bad", [
    ("PointMassAircraft", {"wind_north": float("nan")}, "input wind_north = nan is not finite"),
    ("PointMassAircraft", {"heading_rate_cmd": float("inf")}, "input heading_rate_cmd = inf is not finite"),
    ("WindField", {"east": float("nan")}, "input east = nan is not finite"),
])
def test_non_finite_input_rejects_step_keeps_outputs_and_host_survives(fmus, runner, name, inputs, bad):
    fmu = fmus[name]
    outs = OUTPUTS[name]
    good = {k: 1.0 for k in inputs}
    acts = [["load", "x", str(fmu.path), fmu.dir], ["init", "x"], ["exit", "x"],
            ["set", "x", good], ["step", "x", 0.0, 1.0], ["get", "x", outs],
            ["set", "x", inputs], ["step", "x", 1.0, 1.0], ["step", "x", 1.0, 1.0], ["get", "x", outs],
            ["set", "x", good], ["step", "x", 1.0, 1.0], ["get", "x", outs],
            ["terminate", "x"], ["free", "x"]]
    out = run_actions(runner, acts)
    r = out["results"]
    assert [x["status"] for x in r if x["op"] == "step"] == ["ok", FMI_DISCARD, FMI_DISCARD, "ok"]
    assert r[5]["value"] == r[9]["value"]  # outputs kept at the last good values
    assert all(math.isfinite(v) for v in r[9]["value"] + r[12]["value"])
    errors = [m for s, m in out["messages"] if s == FMI_ERROR]
    assert any(bad in m for m in errors), errors
    assert any("rejected; state and outputs kept" in m for m in errors)


def test_bad_step_size_and_wrong_calls_are_logged_not_fatal(fmus, runner):
    fmu = fmus["PointMassAircraft"]
    acts = [["load", "x", str(fmu.path), fmu.dir],
            ["step", "x", 0.0, 1.0],                     # before initialization
            ["init", "x"], ["exit", "x"],
            ["step", "x", 0.0, 0.0], ["step", "x", 0.0, -1.0], ["step", "x", float("nan"), 1.0],
            ["set", "x", {"turn_rate_max": 1.0}],         # fixed parameter after initialization
            ["set", "x", {"north": 5.0}],                 # an output
            ["step", "x", 0.0, 1.0], ["get", "x", ["north", "turn_rate"]],
            ["reset", "x"], ["init", "x"], ["exit", "x"], ["step", "x", 0.0, 1.0],
            ["terminate", "x"], ["step", "x", 1.0, 1.0], ["free", "x"]]
    out = run_actions(runner, acts)
    st = [x["status"] for x in out["results"] if x["op"] == "step"]
    # out-of-life-cycle calls are errors (the FMU binary's life-cycle table); bad step
    # sizes are discards (the step is rejected, the instance goes on)
    assert st == [FMI_ERROR, FMI_DISCARD, FMI_DISCARD, FMI_DISCARD, "ok", "ok", FMI_ERROR]
    north = out["results"][10]["value"][0]
    assert north == pytest.approx(204.216)  # the output was not overwritten
    text = "\n".join(m for s, m in out["messages"] if s == FMI_ERROR)
    assert "fmi2DoStep is not allowed in state 'instantiated'" in text
    assert "communicationStepSize = 0.0 s" in text and "communicationStepSize = -1.0 s" in text
    assert "parameter turn_rate_max is fixed" in text
    assert "north is an output and cannot be set" in text
    assert "fmi2DoStep is not allowed in state 'terminated'" in text


def test_fmu_recovers_after_reset_from_bad_parameters(fmus, runner):
    fmu = fmus["FlightPlan"]
    acts = [["load", "x", str(fmu.path), fmu.dir], ["init", "x"],
            ["set", "x", {"n_segments": 1, "seg_1_start": -1.0}], ["exit", "x"],
            ["step", "x", 0.0, 1.0], ["reset", "x"], ["init", "x"],
            ["set", "x", {"n_segments": 1, "seg_1_start": 0.0, "seg_1_duration": 10.0,
                          "seg_1_turn_rate": 0.01}],
            ["exit", "x"], ["step", "x", 0.0, 1.0], ["get", "x", ["heading_rate_cmd"]],
            ["terminate", "x"], ["free", "x"]]
    out = run_actions(runner, acts)
    st = [x["status"] for x in out["results"] if x["op"] == "step"]
    assert st == [FMI_DISCARD, "ok"]
    assert out["results"][10]["value"] == [0.01]
    assert any("seg_1_start = -1.0 s is out of range; allowed range is >= 0 s" in m
               for s, m in out["messages"])


def test_fmus_run_in_a_clean_environment_without_the_project(fmus, runner, clean_python, tmp_path):
    py, root = clean_python
    # fresh copies of the FMUs, unzipped where no project code can be found
    acts = []
    for name in NAMES:
        src = fmus[name]
        dst = tmp_path / name
        shutil.copytree(src.dir, dst)
        acts.append(["load", name, str(src.path), str(dst)])
    p = dict(AIRCRAFT_PARAMS, initial_east=-6000.0, initial_heading=math.pi / 2)
    acts += [["init", "FlightPlan"], ["set", "FlightPlan", _plan_params(PLAN_SEGMENTS)], ["exit", "FlightPlan"],
             ["init", "WindField"], ["set", "WindField", _wind_params(WIND_TABLE)],
             ["set", "WindField", {"north": p["initial_north"], "east": p["initial_east"]}],
             ["exit", "WindField"]]
    wn0, we0 = WindProfile(**WIND_TABLE).at(p["initial_north"], p["initial_east"])
    acts += [["init", "PointMassAircraft"], ["set", "PointMassAircraft", p],
             ["set", "PointMassAircraft", {"wind_north": wn0, "wind_east": we0}],
             ["exit", "PointMassAircraft"]]
    # open loop here (the runner has no data flow): fixed commands and wind
    n, h = 200, 0.5
    for k in range(n):
        acts += [["set", "PointMassAircraft", {"heading_rate_cmd": 0.01, "acceleration_cmd": 0.2,
                                               "wind_north": 5.0, "wind_east": -3.0}],
                 ["step", "PointMassAircraft", k * h, h], ["step", "FlightPlan", k * h, h]]
    acts += [["set", "WindField", {"north": 100.0, "east": 1000.0}], ["step", "WindField", 0.0, h],
             ["get", "PointMassAircraft", AIRCRAFT_OUTPUTS],
             ["get", "WindField", ["wind_north", "wind_east"]],
             ["get", "FlightPlan", ["heading_rate_cmd", "acceleration_cmd"]]]
    acts += [[op, name] for name in NAMES for op in ("terminate", "free")]
    out = run_actions(runner, acts, python=str(py), cwd=root, isolated=True)
    assert all(r["status"] == "ok" for r in out["results"]), [r for r in out["results"] if r["status"] != "ok"]
    # the project code came from inside the FMU, not from an installation
    assert out["plant_models"] is not None and str(tmp_path) in out["plant_models"]
    assert out["pythonfmu"] is not None and str(tmp_path) in out["pythonfmu"]
    plain = _plain_aircraft(p, wn0, we0)
    for _ in range(n):
        plain.step(0.01, 0.2, 5.0, -3.0, h)
    o = plain.outputs()
    gets = [r["value"] for r in out["results"] if r["op"] == "get"]
    assert_close(gets[0], [o[x] for x in AIRCRAFT_OUTPUTS], what="aircraft")
    assert_close(gets[1], WindProfile(**WIND_TABLE).at(100.0, 1000.0), what="wind")
    assert_close(gets[2], FlightPlan(PLAN_SEGMENTS).commands(n * h), what="plan")


def test_variables_table_is_generated_from_the_model_description(fmus):
    from fmus.tables import variables_table

    md = variables_table(fmus["WindField"].path)
    lines = md.strip().splitlines()
    assert lines[0] == "| name | causality | unit | start | at the start time depends on | description |"
    assert ("| `east_bp_{i}` (i = 1..32) | parameter | m | 0.0 ... 31.0 |  | East position of "
            "table point {i} (strictly increasing) |") in lines
    assert "| `east` | input | m | 0.0 |  | East position where the wind is wanted |" in lines
    assert ("| `wind_north` | output | m/s |  | `east` | Wind north component at the "
            "position |") in lines
    ac = variables_table(fmus["PointMassAircraft"].path)
    for v in fmus["PointMassAircraft"].md.modelVariables:
        assert f"| `{v.name}` | {v.causality} | {v.unit} |" in ac
        assert v.description in ac


def test_corrupt_serialized_state_is_rejected_and_logged(fmus, open_instances):
    inst = open_instances(fmus["PointMassAircraft"])
    inst.initialize(AIRCRAFT_PARAMS)
    inst.step(0.0, 1.0)
    before = inst.get(AIRCRAFT_OUTPUTS)
    with pytest.raises(FMICallException) as failed:
        inst.slave.deSerializeFMUstate(b"this is not a state")
    assert failed.value.status == FMI_ERROR
    assert inst.get(AIRCRAFT_OUTPUTS) == before
    assert any("fmi2DeSerializeFMUstate" in m and "not a serialized state" in m
               for m in inst.errors())
    inst.step(1.0, 1.0)  # still usable


def test_many_instances_do_not_grow_sys_path(fmus, open_instances):
    resources = str(Path(fmus["WindField"].dir) / "resources")
    for k in range(6):
        inst = open_instances(fmus["WindField"], f"w{k}")
        inst.initialize()
        inst.slave.reset()
    assert sys.path.count(resources) == 1
