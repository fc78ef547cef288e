"""Initialization Mode as FMI defines it, for every FMU of the project (FMI 2.0 and the
FMI 3.0 guidance): outputs computed on demand from the current parameters and inputs,
the same right after exitInitializationMode; the dependencies the model descriptions
declare against what the FMUs do when an input is perturbed; the master's
initialization of a system (the order of the declared dependencies, an algebraic loop
iterated to its fixed point or refused with the loop named)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from cosim import initialization  # noqa: E402
from cosim.master import Component, Connection, Master, MasterError  # noqa: E402
from guidance_fmu.law import AircraftState, GuidanceParams, RendezvousGuidance  # noqa: E402
from guidance_fmu.link import LinkGuidance  # noqa: E402
from plant_models import FlightPlan, WindProfile  # noqa: E402
from plant_models.flight_plan import Segment  # noqa: E402

HERE = Path(__file__).resolve().parent

# --------------------------------------------------------------- the cases, per FMU
POINT_MASS = dict(initial_north=4572.0, initial_east=-11125.2, initial_heading=1.5708,
                  initial_airspeed=228.6)
WIND_TABLE = dict(n_points=2, east_bp_1=-12000.0, east_bp_2=9000.0, wind_north_bp_1=-5.0,
                  wind_north_bp_2=7.5, wind_east_bp_1=2.0, wind_east_bp_2=-1.0,
                  uniform_north=0.25, uniform_east=0.5)
GUIDANCE_INPUTS = dict(
    receiver_north=4572.0, receiver_east=-11125.2, receiver_v_north=-5.6,
    receiver_v_east=228.6, receiver_heading=1.5708, receiver_airspeed=228.6,
    tanker_north=-3048.0, tanker_east=0.0, tanker_v_north=-204.2, tanker_v_east=-3.1,
    tanker_heading=3.14159, tanker_airspeed=204.216, tanker_turn_rate=0.01)


def _guidance_expected(params, inputs):
    rec = AircraftState(*(inputs[f"receiver_{n}"] for n in
                          ("north", "east", "v_north", "v_east", "heading", "airspeed")), 0.0)
    tnk = AircraftState(*(inputs[f"tanker_{n}"] for n in
                          ("north", "east", "v_north", "v_east", "heading", "airspeed",
                           "turn_rate")))
    return vars(LinkGuidance(GuidanceParams(**params)).evaluate(rec, tnk))


def _point_mass_expected(params, inputs):
    hdg, v = params["initial_heading"], params["initial_airspeed"]
    vn = v * math.cos(hdg) + inputs["wind_north"]
    ve = v * math.sin(hdg) + inputs["wind_east"]
    return {"north": params["initial_north"], "east": params["initial_east"],
            "heading": hdg, "airspeed": v, "v_north": vn, "v_east": ve,
            "groundspeed": math.hypot(vn, ve), "turn_rate": 0.0, "accel": 0.0}


def _wind_expected(params, inputs):
    n = params["n_points"]
    profile = WindProfile(
        east_breakpoints=[params[f"east_bp_{k}"] for k in range(1, n + 1)],
        north_values=[params[f"wind_north_bp_{k}"] for k in range(1, n + 1)],
        east_values=[params[f"wind_east_bp_{k}"] for k in range(1, n + 1)],
        uniform_north=params["uniform_north"], uniform_east=params["uniform_east"])
    wn, we = profile.at(inputs["north"], inputs["east"])
    return {"wind_north": wn, "wind_east": we}


def _plan_expected(params, inputs):
    plan = FlightPlan([Segment(params["seg_1_start"], params["seg_1_duration"],
                               params["seg_1_turn_rate"], params["seg_1_accel"])])
    r, a = plan.commands(0.0)
    return {"heading_rate_cmd": r, "acceleration_cmd": a}


#: FMU -> (parameters, inputs, the outputs they give at the start time: from the plain
#: models directly, None for "only finite")
CASES = {
    "PointMassAircraft": (POINT_MASS, dict(wind_north=3.5, wind_east=-2.25,
                                           heading_rate_cmd=0.01, acceleration_cmd=0.3),
                          _point_mass_expected),
    "WindField": (WIND_TABLE, dict(north=1500.0, east=-4000.0), _wind_expected),
    "FlightPlan": (dict(n_segments=1, seg_1_start=0.0, seg_1_duration=30.0,
                        seg_1_turn_rate=-0.02, seg_1_accel=0.1), {}, _plan_expected),
    "RendezvousGuidance": (dict(kappa=1.5, lookahead_distance=2000.0), GUIDANCE_INPUTS,
                           _guidance_expected),
    "JSBSimAircraft": (dict(POINT_MASS, initial_altitude=7000.0),
                       dict(wind_north=3.5, wind_east=-2.25, heading_rate_cmd=0.01), None),
    "Datalink": (dict(rate=5.0, latency=0.2), {f"true_{n}": 100.0 + k for k, n in enumerate(
        ("north", "east", "v_north", "v_east", "heading", "airspeed", "turn_rate"))}, None),
}


def _outputs(fmu):
    return [v for v in fmu.md.modelVariables if v.causality == "output"]


def _read(inst, variables):
    out = {}
    reals = [v for v in variables if v.type == "Real"]
    ints = [v for v in variables if v.type == "Integer"]
    out.update(zip((v.name for v in reals), inst.slave.getReal([v.valueReference for v in reals])))
    if ints:
        out.update(zip((v.name for v in ints),
                       inst.slave.getInteger([v.valueReference for v in ints])))
    return out


def _enter(inst, params, inputs, start=0.0):
    inst.slave.setupExperiment(startTime=start)
    inst.slave.enterInitializationMode()
    inst.set(**params)
    inst.set(**inputs)


@pytest.mark.parametrize("name", list(CASES))
def test_every_output_is_computed_in_initialization_mode_and_kept_by_the_exit(
        name, fmus, open_instances):
    params, inputs, expected = CASES[name]
    inst = open_instances(fmus[name])
    _enter(inst, params, inputs)
    outputs = _outputs(fmus[name])
    during = _read(inst, outputs)
    inst.slave.exitInitializationMode()
    after = _read(inst, outputs)
    assert during == after
    assert all(math.isfinite(v) for v in during.values())
    if expected is not None:
        want = expected(params, inputs)
        assert {k: during[k] for k in want} == want
    if name == "JSBSimAircraft":    # its own frame: the parameters to the last digits
        for port in ("north", "east", "heading", "airspeed", "altitude"):
            assert during[port] == pytest.approx(params[f"initial_{port}"], rel=1e-9)
    if name == "Datalink":          # no message has arrived at the start time
        assert during["valid"] == 0.0
    assert inst.errors() == []


@pytest.mark.parametrize("name", [n for n, (_, inputs, _) in CASES.items() if inputs])
def test_a_set_in_initialization_mode_is_seen_by_the_next_get(name, fmus, open_instances):
    """The outputs follow every set, whatever the order of the host's calls: a get, a
    set, a get again (FlightPlan, which has no inputs: below)."""
    params, inputs, expected = CASES[name]
    inst = open_instances(fmus[name])
    _enter(inst, {}, {})
    outputs = _outputs(fmus[name])
    start = _read(inst, outputs)
    inst.set(**params)
    inst.set(**inputs)
    now = _read(inst, outputs)
    if expected is not None:
        assert {k: now[k] for k in expected(params, inputs)} == expected(params, inputs)
    if name != "Datalink":
        assert now != start


def test_a_parameter_set_in_initialization_mode_is_seen_by_the_next_get(fmus, open_instances):
    params, _, expected = CASES["FlightPlan"]
    inst = open_instances(fmus["FlightPlan"])
    _enter(inst, {}, {})
    assert inst.get(["heading_rate_cmd"]) == [0.0]
    inst.set(**params)
    assert inst.get(["heading_rate_cmd"]) == [expected(params, {})["heading_rate_cmd"]]


def test_invalid_parameters_in_initialization_mode_read_as_start_values(fmus, open_instances):
    """While the parameters cannot be initialized from, the outputs are their start
    values (the exit then logs why and the instance is invalid), not a stale value."""
    inst = open_instances(fmus["PointMassAircraft"])
    _enter(inst, POINT_MASS, {})
    assert inst.get(["north"]) == [POINT_MASS["initial_north"]]
    inst.set(initial_airspeed=500.0)            # above airspeed_max
    assert inst.get(["north", "airspeed"]) == [0.0, 204.216]
    inst.slave.exitInitializationMode()
    assert inst.get(["north", "airspeed"]) == [0.0, 204.216]
    assert any("initial_airspeed" in m for m in inst.errors())


# ---------------------------------------------------------------- the dependencies
def _perturbed(name, value):
    if name.endswith("_valid"):
        return 0.0 if value > 0.5 else 1.0
    return value * 1.01 + 0.37


def _measured(inst, fmu, read_outputs):
    """Output name -> the inputs whose perturbation changes it, now (each input put back
    before the next)."""
    inputs = [v for v in fmu.md.modelVariables if v.causality == "input"]
    outputs = _outputs(fmu)
    base = read_outputs(inst, outputs)
    found = {name: set() for name in base}
    for var in inputs:
        (old,) = inst.slave.getReal([var.valueReference])
        inst.slave.setReal([var.valueReference], [_perturbed(var.name, old)])
        now = read_outputs(inst, outputs)
        inst.slave.setReal([var.valueReference], [old])
        for out, value in now.items():
            if value != base[out]:
                found[out].add(var.name)
    assert read_outputs(inst, outputs) == base      # put back: the same outputs again
    return found


#: (parameters, inputs, start time) per FMU at which the dependencies are measured;
#: the guidance at a second point too, over its datalink inputs (times of validity
#: before the start time: the trackers extrapolate, with the receiver's turn rate)
POINTS = {name: [(p, i, 0.0)] for name, (p, i, _) in CASES.items()}
POINTS["RendezvousGuidance"].append(
    ({}, dict(GUIDANCE_INPUTS, receiver_turn_rate=0.02, receiver_time_of_validity=9.5,
              tanker_time_of_validity=9.25), 10.0))


#: FMUs whose outputs are declared to depend on their inputs as a whole (the outputs
#: that depend on none named): the guidance (which inputs matter changes with the
#: law's mode and limits) and the 6-DOF aircraft (its trim in the wind is numerical:
#: which outputs change, in their last digits, varies with the values)
AS_A_WHOLE = {"RendezvousGuidance": (),
              "JSBSimAircraft": ("north", "east", "turn_rate", "accel", "altitude")}


@pytest.mark.parametrize("name", list(CASES))
def test_the_declared_dependencies_are_the_measured_ones(name, fmus, open_instances):
    """In Initialization Mode each output changes with exactly the inputs its
    InitialUnknowns entry names (:data:`AS_A_WHOLE`: each output with some of them, all
    of them together); after the exit no output changes with an
    input until the next step, as the Outputs entries say (dependencies="")."""
    fmu = fmus[name]
    declared = initialization.dependencies_of(fmu.md)
    assert set(declared) == {v.name for v in _outputs(fmu)}
    assert all(d is not None for d in declared.values())    # every one declared
    assert all(u.dependencies == [] for u in fmu.md.outputs)
    union = {out: set() for out in declared}
    for params, inputs, start in POINTS[name]:
        inst = open_instances(fmu)
        _enter(inst, params, inputs, start)
        measured = _measured(inst, fmu, _read)
        for out, found in measured.items():
            union[out] |= found
        # after the exit, and after a step: nothing until the next step
        inst.slave.exitInitializationMode()
        assert all(not found for found in _measured(inst, fmu, _read).values())
        inst.step(start, 0.0125)
        assert all(not found for found in _measured(inst, fmu, _read).values())
        assert inst.errors() == []
    if name in AS_A_WHOLE:
        everything = set().union(*union.values())
        for out, found in union.items():
            assert found <= declared[out], out
        assert everything == set().union(*declared.values())
        for out in AS_A_WHOLE[name]:
            assert union[out] == set(declared[out]) == set(), out
    else:
        assert union == {out: set(d) for out, d in declared.items()}


def test_the_declared_dependencies_list_the_parameters_as_knowns(fmus):
    """FMI 2.0 counts the parameters (initial="exact") among the knowns of
    Initialization Mode: every InitialUnknowns entry names them."""
    for name in CASES:
        md = fmus[name].md
        params = {v.name for v in md.modelVariables if v.causality == "parameter"}
        for unknown in md.initialUnknowns:
            assert params <= {v.name for v in unknown.dependencies}, (name, unknown.variable.name)


# -------------------------------------------------------------------- FMI 3.0
@pytest.fixture(scope="module")
def fmu3(fmus):
    from fmus.build import versioned_name

    return fmus[versioned_name("RendezvousGuidance", 3)].path


def _fmu3_instance(path, name="g3"):
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    unzipped = path.parent / f"{path.stem}_unzipped"
    if not unzipped.is_dir():
        extract(str(path), unzipdir=str(unzipped))
    md = read_model_description(str(path))
    slave = FMU3Slave(guid=md.guid, unzipDirectory=str(unzipped),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    slave.instantiate()
    return md, slave


def test_fmi3_guidance_computes_its_outputs_in_initialization_mode(fmu3):
    md, slave = _fmu3_instance(fmu3)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables
               if v.causality == "output" and v.type == "Float64"]
    params = dict(kappa=1.5, lookahead_distance=2000.0)
    try:
        slave.enterInitializationMode(startTime=0.0)
        values = dict(params, **GUIDANCE_INPUTS)
        slave.setFloat64([vr[k] for k in values], list(values.values()))
        during = slave.getFloat64([vr[n] for n in outputs])
        mode_during = slave.getInt32([vr["mode"]])[0]
        slave.exitInitializationMode()
        after = slave.getFloat64([vr[n] for n in outputs])
        assert list(during) == list(after)
        assert slave.getInt32([vr["mode"]])[0] == mode_during
        rec = AircraftState(*(GUIDANCE_INPUTS[f"receiver_{n}"] for n in
                              ("north", "east", "v_north", "v_east", "heading", "airspeed")),
                            0.0)
        tnk = AircraftState(*(GUIDANCE_INPUTS[f"tanker_{n}"] for n in
                              ("north", "east", "v_north", "v_east", "heading", "airspeed",
                               "turn_rate")))
        want = vars(RendezvousGuidance(GuidanceParams(**params)).evaluate(rec, tnk))
        assert dict(zip(outputs, during)) == {n: want[n] for n in outputs}
        assert mode_during == want["mode"]
        assert 0.0 < during[outputs.index("range")]
        # the declaration: every InitialUnknown on every input, no Output on any
        inputs = {v.name for v in md.modelVariables if v.causality == "input"}
        assert all(u.dependencies == [] for u in md.outputs)
        for unknown in md.initialUnknowns:
            assert inputs <= {v.name for v in unknown.dependencies}
    finally:
        slave.terminate()
        slave.freeInstance()


# ------------------------------------------------------ the master's initialization
def test_the_plan_orders_outputs_after_what_they_depend_on():
    cons = [Connection("b.y", "c.u"), Connection("a.y", "b.u"), Connection("c.y", "d.u")]
    deps = {"a": {"y": frozenset()}, "b": {"y": frozenset({"u"})},
            "c": {"y": None}, "d": {}}
    stages = initialization.plan(cons, deps)
    assert [s.outputs for s in stages] == [("a.y",), ("b.y",), ("c.y",)]
    assert not any(s.loop for s in stages)
    # an output that does not depend on the input: no loop although the instances are
    cons = [Connection("p.x", "w.x"), Connection("w.v", "p.v")]
    deps = {"p": {"x": frozenset()}, "w": {"v": frozenset({"x"})}}
    assert [s.outputs for s in initialization.plan(cons, deps)] == [("p.x",), ("w.v",)]
    # every input (None): a loop
    deps = {"p": {"x": None}, "w": {"v": frozenset({"x"})}}
    (stage,) = initialization.plan(cons, deps)
    assert stage.loop and set(stage.outputs) == {"p.x", "w.v"}
    assert initialization.loop_text(stage) == "p.x -> w.x, w.v -> p.v"


@pytest.fixture(scope="module")
def loop_toy(tmp_path_factory):
    from fmus.build import FmuSpec, build_fmus

    (path,) = build_fmus(tmp_path_factory.mktemp("looptoy"),
                         [FmuSpec("LoopToy", str(HERE / "loop_toy_fmu.py"), packages=())])
    return path


LOOP = [Connection("a.y", "b.u"), Connection("b.y", "a.u")]


def test_an_algebraic_loop_is_iterated_to_its_fixed_point(loop_toy):
    comps = [Component("a", loop_toy, {"gain": 0.5, "offset": 1.0}),
             Component("b", loop_toy, {"gain": -0.25, "offset": 2.0})]
    with Master(comps, LOOP, step=0.1) as m:
        (stage,) = m.initialization_plan()
        assert stage.loop
        m.start()
        a = m._instances["a"].get_real("y")
        b = m._instances["b"].get_real("y")
    # a = 0.5 b + 1, b = -0.25 a + 2: a = 2 / 1.125, b = -0.25 a + 2
    assert a == pytest.approx(2.0 / 1.125, rel=1e-11)
    assert b == pytest.approx(-0.25 * 2.0 / 1.125 + 2.0, rel=1e-11)


def test_an_algebraic_loop_without_a_fixed_point_to_reach_is_refused_naming_it(loop_toy):
    comps = [Component("a", loop_toy, {"gain": 2.0, "offset": 1.0}),
             Component("b", loop_toy, {"gain": 1.5, "offset": 0.0})]
    with Master(comps, LOOP, step=0.1) as m:
        with pytest.raises(MasterError) as info:
            m.start()
    text = str(info.value)
    assert "algebraic loop a.y -> b.u, b.y -> a.u" in text
    assert "do not converge" in text and "dependencies" in text


def test_the_master_reads_the_initial_values_where_they_are_consistent(loop_toy):
    """A chain a -> b: b's input has a's initial output before b's is read, so the
    first recorded row is the true initial state (not b's output for u = 0)."""
    comps = [Component("a", loop_toy, {"gain": 1.0, "offset": 3.0}),
             Component("b", loop_toy, {"gain": 2.0, "offset": 0.0})]
    with Master(comps, [Connection("a.y", "b.u")], step=0.1) as m:
        res = m.run(0.3, record=["a.y", "b.y"])
    assert res.columns["a.y"][0] == 3.0          # a.u = 0: y = 3
    assert res.columns["b.y"][0] == 6.0          # b.u = a.y = 3 at t = 0
    assert res.columns["b.y"][1] == 6.0


# ------------------------------------------------------ docs/initialization.md's example
def test_the_documented_example_drives_the_guidance_fmu_alone(fmus, capsys):
    """docs/initialization.md's fmpy example, run as it stands on the built FMU: the range and the
    commands read at t = 0 (in Initialization Mode) are the guidance's for the Fig. 2
    start, those of the first row of the project's own run."""
    import contextlib
    import io
    import re

    from cosim import reference, scenario

    text = (HERE.parent / "docs" / "initialization.md").read_text(encoding="utf-8")
    block = text.split("<!-- example:guidance-alone -->", 1)[1]
    code = re.search(r"```python\n(.*?)```", block, re.S).group(1)
    assert 'fmu = "fmus/RendezvousGuidance.fmu"' in code
    code = code.replace('"fmus/RendezvousGuidance.fmu"', repr(str(fmus["RendezvousGuidance"].path)))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "docs/initialization.md example", "exec"), {})      # noqa: S102
    lines = out.getvalue().splitlines()
    first = reference.simulate_in_process(dataclasses.replace(scenario.load("fig2").case,
                                                   stop_time=0.02)).columns
    assert lines[0] == (f"t = 0: range {first['guidance.range'][0]:.1f} m, heading-rate "
                        f"command {first['guidance.heading_rate_cmd'][0]:.5f} rad/s")
    assert lines[0] == "t = 0: range 12028.0 m, heading-rate command -0.02887 rad/s"
    assert "t = 0: range 12028.0 m, heading-rate command -0.02887 rad/s" in block
    assert lines[1].startswith("t = 1 s: range ")
