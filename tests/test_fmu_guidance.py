"""RendezvousGuidance.fmu through fmpy, and the generated FMU tables (docs/fmu-variables.md).

The guidance is fed recorded aircraft states: the reference simulation of the Fig. 2
start with the receiver initially flying north, away from the rendezvous geometry,
so that one run goes through all three guidance modes (reorientation turn, PN on the
rendezvous point, PN on the look-ahead point) while the tanker flies its 180 deg turn.
Every FMU result is compared with the plain ``guidance_fmu.RendezvousGuidance`` fed the
same states.

Fixtures (the FMUs built once per session, the subprocess runner, the clean virtual
environment) are in conftest.py and shared with test_fmu_plants.py.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402
from fmu_support import FMI_DISCARD, FMI_ERROR, assert_close, run_actions  # noqa: E402

from cosim import case as case_mod, reference, scenario  # noqa: E402
from fmus import tables as fmu_tables  # noqa: E402
from fmus.build import UNIT_EXPONENTS  # noqa: E402
from guidance_fmu.interface import AIRSPEED_START, LINK_INPUTS  # noqa: E402
from guidance_fmu.link import TRACKING_PARAMETERS  # noqa: E402
from guidance_fmu import (MODE_PN, MODE_PN_LOOKAHEAD, MODE_REORIENT, PARAMETERS,  # noqa: E402
                          AircraftState, GuidanceOutput, GuidanceParams, RendezvousGuidance)
from plant_models import FlightPlan, WindProfile  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
STATE_FIELDS = ("north", "east", "v_north", "v_east", "heading", "airspeed")
INPUTS = ([f"receiver_{f}" for f in STATE_FIELDS] + [f"tanker_{f}" for f in STATE_FIELDS]
          + ["tanker_turn_rate"])
#: Real outputs, in GuidanceOutput order; ``mode`` is the one Integer output.
REAL_OUTPUTS = [f.name for f in dataclasses.fields(GuidanceOutput) if f.name != "mode"]
REC_STEP = 1.0 / 80.0     # the reference run's step: the recorded trajectory's spacing
COARSE = 20               # the 1,000-step comparison uses every 20th state (h = 0.25 s)


# ------------------------------------------------------------------ recorded inputs
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@pytest.fixture(scope="module")
def trajectory():
    """Input dicts, one per 1/80 s from t = 0 to 260 s, from the reference simulation.

    The reference does not record the tanker's turn rate; it is taken from the
    recorded headings (heading change over the step), so it follows the turn.
    """
    case = scenario.load("fig2").case
    case = dataclasses.replace(case, receiver=dict(case.receiver, heading=0.0),
                               stop_time=260.0 + 2 * REC_STEP)
    cols = reference.simulate_in_process(case).columns
    n = len(cols["time"]) - 1
    assert n >= 260.0 / REC_STEP
    rows = []
    for k in range(n):
        row = {f"{who}_{f}": cols[f"{who}.{f}"][k] for who in ("receiver", "tanker")
               for f in STATE_FIELDS}
        dpsi = _wrap(cols["tanker.heading"][k + 1] - cols["tanker.heading"][k])
        row["tanker_turn_rate"] = dpsi / REC_STEP
        rows.append(row)
    return rows


def _states(row):
    rec = AircraftState(*(row[f"receiver_{f}"] for f in STATE_FIELDS))
    tnk = AircraftState(*(row[f"tanker_{f}"] for f in STATE_FIELDS), row["tanker_turn_rate"])
    return rec, tnk


def _plain_row(out: GuidanceOutput):
    return [getattr(out, n) for n in REAL_OUTPUTS], out.mode


def _fmu_row(inst):
    mode = inst.slave.getInteger([inst.fmu.vr["mode"]])[0]
    return inst.get(REAL_OUTPUTS), mode


def _run(inst, rows, k0, h):
    """Feed ``rows`` (the states at t = (k0 + i) h) and step; outputs after each step."""
    result = []
    for i, row in enumerate(rows):
        inst.set(**row)
        inst.step((k0 + i) * h, h)
        result.append(_fmu_row(inst))
    return result


def _compare_with_plain(inst, law, rows, h, what):
    modes = set()
    for k, row in enumerate(rows):
        inst.set(**row)
        inst.step(k * h, h)
        got, got_mode = _fmu_row(inst)
        want, want_mode = _plain_row(law.update(*_states(row), h))
        assert_close(got, want, tol=1e-12, what=f"{what} step {k}")
        assert got_mode == want_mode, f"{what} step {k}"
        modes.add(got_mode)
    return modes


# -------------------------------------------------------- equivalence with plain law
def test_guidance_fmu_matches_plain_law_over_1000_steps(fmus, open_instances, trajectory):
    rows = trajectory[::COARSE][:1000]
    assert len(rows) == 1000
    h = COARSE * REC_STEP
    inst = open_instances(fmus["RendezvousGuidance"])
    inst.initialize()
    # before the first step: the law's outputs for the inputs' start values, at once
    # (not zero: a host that reads the range before stepping gets the true one)
    start = AircraftState(0.0, 0.0, 0.0, 0.0, 0.0, AIRSPEED_START)
    want, want_mode = _plain_row(RendezvousGuidance().evaluate(start, start))
    got, mode = _fmu_row(inst)
    assert (got, mode) == (want, want_mode)
    modes = _compare_with_plain(inst, RendezvousGuidance(), rows, h, "guidance")
    assert modes == {MODE_REORIENT, MODE_PN, MODE_PN_LOOKAHEAD}
    # the inputs really vary: the tanker turns and the receiver changes heading
    planned = max(abs(seg.turn_rate) for seg in scenario.load("fig2").case.flight_plan.segments)
    assert max(abs(r["tanker_turn_rate"]) for r in rows) == pytest.approx(planned, rel=1e-6)
    assert max(r["receiver_heading"] for r in rows) - min(r["receiver_heading"] for r in rows) > 1.0
    assert inst.errors() == []


def test_guidance_fmu_with_non_default_parameters_matches_plain_law(fmus, open_instances, trajectory):
    params = dict(kappa=2.5, k=1.0, turn_rate_max=math.radians(3.0), accel_max=0.9,
                  airspeed_min=170.0, airspeed_max=250.0, standoff_behind=45.0,
                  lookahead_distance=2500.0, gain_min=2.5, gain_max=20.0,
                  speed_time_constant=0.0, stopping_fraction=0.3, turnback=0.0,
                  turnback_margin=30.0, turnback_gap=500.0, turnback_intercept_time=900.0,
                  turnback_brake_fraction=0.4, turnback_handback_range=500.0,
                  turnback_turn_margin=10.0, turnback_far_range=30000.0)
    assert set(params) == {p.name for p in PARAMETERS}
    inst = open_instances(fmus["RendezvousGuidance"])
    inst.initialize(params)
    start = AircraftState(0.0, 0.0, 0.0, 0.0, 0.0, AIRSPEED_START)
    law = RendezvousGuidance(GuidanceParams(**params))
    assert _fmu_row(inst) == _plain_row(law.evaluate(start, start))
    assert law.gain == 2.5      # evaluate left the law as it was
    modes = _compare_with_plain(inst, RendezvousGuidance(GuidanceParams(**params)),
                                trajectory[::COARSE][:1000], COARSE * REC_STEP, "custom")
    assert MODE_PN in modes and MODE_PN_LOOKAHEAD in modes
    assert inst.errors() == []


# ------------------------------------------------------------------- model description
def test_guidance_validate_fmu_reports_no_problem(fmus):
    assert validate_fmu(str(fmus["RendezvousGuidance"].path)) == []


def test_guidance_model_description(fmus):
    fmu = fmus["RendezvousGuidance"]
    md = fmu.md
    assert md.coSimulation.modelIdentifier == "RendezvousGuidance"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    by_causality = {}
    for v in md.modelVariables:
        by_causality.setdefault(v.causality, []).append(v.name)
    assert by_causality["parameter"] == [p.name for p in PARAMETERS + TRACKING_PARAMETERS]
    assert by_causality["input"] == INPUTS + [name for name, *_ in LINK_INPUTS]
    assert by_causality["output"] == ["mode"] + REAL_OUTPUTS
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description and v.description.strip(), v.name
        if v.type == "Real":
            assert v.unit in units and v.unit in UNIT_EXPONENTS, v.name  # SI, with a definition
        else:
            assert (v.name, v.type) == ("mode", "Integer")
    assert fmu.vars["heading_rate_cmd"].unit == "rad/s"
    assert fmu.vars["acceleration_cmd"].unit == "m/s2"
    for spec in PARAMETERS:
        v = fmu.vars[spec.name]
        assert float(v.start) == spec.default, spec.name   # exact round trip of the default
        assert v.unit == spec.unit and v.description == spec.description, spec.name
    for name in INPUTS:   # the airspeeds must be > 0, also at initialization
        want = 204.216 if name.endswith("_airspeed") else 0.0
        assert float(fmu.vars[name].start) == want, name
    for name, unit, start, _ in LINK_INPUTS:    # a perfect link unless connected
        assert (float(fmu.vars[name].start), fmu.vars[name].unit) == (start, unit), name
    assert fmu.vars["tanker_valid"].start in ("1.0", "1")
    outputs = set(by_causality["output"])
    assert {u.variable.name for u in md.outputs} == outputs
    assert {u.variable.name for u in md.initialUnknowns} == outputs


def test_guidance_fmu_bundles_the_law_and_no_other_project_code(fmus):
    import zipfile

    with zipfile.ZipFile(fmus["RendezvousGuidance"].path) as zf:
        files = set(zf.namelist())
    assert {"resources/rendezvous_guidance_fmu.py", "resources/rendezvous_fmu_base.py",
            "resources/guidance_fmu/law.py", "resources/guidance_fmu/estimator.py"} <= files
    assert not any(f.startswith(("resources/cosim/", "resources/plant_models/")) for f in files)
    assert not any("__pycache__" in f for f in files)


# ----------------------------------------------------------------------- state, reset
def test_save_at_100s_restore_and_serialize_give_bit_identical_runs(fmus, open_instances, trajectory):
    h = REC_STEP
    k_save = 8000                       # t = 100 s
    k_end = 14400                       # run on to 180 s, through the look-ahead switch (173 s)
    inst = open_instances(fmus["RendezvousGuidance"])
    inst.initialize()
    before = _run(inst, trajectory[:k_save], 0, h)
    gain_at_save, mode_at_save = before[-1][0][REAL_OUTPUTS.index("gain")], before[-1][1]
    # PN engaged long ago and the gain has adapted: the latch and gain are state
    assert mode_at_save == MODE_PN and gain_at_save != GuidanceParams().gain_min
    state = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(state)
    first = _run(inst, trajectory[k_save:k_end], k_save, h)
    assert {m for _, m in first} == {MODE_PN, MODE_PN_LOOKAHEAD}
    inst.slave.setFMUstate(state)
    second = _run(inst, trajectory[k_save:k_end], k_save, h)
    assert second == first

    # the serialized state carries everything, parameters included: an instance set up
    # with other parameters continues exactly as the saved one
    other = open_instances(fmus["RendezvousGuidance"], "other")
    other.initialize({"kappa": 7.0, "standoff_behind": 80.0, "gain_min": 3.0})
    restored = other.slave.deSerializeFMUstate(bytes(blob))
    other.slave.setFMUstate(restored)
    third = _run(other, trajectory[k_save:k_end], k_save, h)
    assert third == first

    # without the state, the same inputs give other commands (gain re-initialized)
    fresh = open_instances(fmus["RendezvousGuidance"], "fresh")
    fresh.initialize(start=k_save * h)      # its clock must start where the steps do
    unrestored = _run(fresh, trajectory[k_save:k_save + 10], k_save, h)
    assert [r[0] for r in unrestored] != [r[0] for r in first[:10]]

    inst.slave.freeFMUstate(state)
    other.slave.freeFMUstate(restored)
    assert inst.errors() == [] and other.errors() == [] and fresh.errors() == []


def test_reset_then_second_run_is_identical(fmus, open_instances, trajectory):
    params = {"kappa": 0.5, "standoff_behind": 30.0}
    rows = trajectory[:3000:2]
    h = 2 * REC_STEP
    inst = open_instances(fmus["RendezvousGuidance"])
    inst.initialize(params)
    initial = _fmu_row(inst)
    first = _run(inst, rows, 0, h)
    inst.slave.reset()
    inst.initialize(params)
    assert _fmu_row(inst) == initial
    second = _run(inst, rows, 0, h)
    assert second == first
    # after a reset the defaults are back: a run without parameters differs
    inst.slave.reset()
    inst.initialize()
    assert _run(inst, rows[:50], 0, h) != first[:50]
    assert inst.errors() == []


# ---------------------------------------------------------------------- isolation
def test_two_guidance_instances_are_independent(fmus, open_instances, trajectory):
    pa = {"kappa": 0.3}
    pb = {"kappa": 4.0, "standoff_behind": 60.0, "lookahead_distance": 0.0}
    a = open_instances(fmus["RendezvousGuidance"], "a")
    b = open_instances(fmus["RendezvousGuidance"], "b")
    a.initialize(pa)
    b.initialize(pb)
    la, lb = RendezvousGuidance(GuidanceParams(**pa)), RendezvousGuidance(GuidanceParams(**pb))
    h = COARSE * REC_STEP
    rows = trajectory[::COARSE][:1000]
    differ = 0
    for k, row in enumerate(rows):
        # interleaved set/step/get on the same states: only the parameters differ
        a.set(**row)
        b.set(**row)
        a.step(k * h, h)
        b.step(k * h, h)
        ga, gb = _fmu_row(a), _fmu_row(b)
        assert_close(ga[0], _plain_row(la.update(*_states(row), h))[0], what=f"a step {k}")
        assert_close(gb[0], _plain_row(lb.update(*_states(row), h))[0], what=f"b step {k}")
        differ += ga[0] != gb[0]
    assert differ == len(rows)
    # an error in one instance leaves the other untouched
    a.set(receiver_north=float("nan"))
    with pytest.raises(FMICallException):
        a.step(1000 * h, h)
    b.set(**rows[0])
    b.step(1000 * h, h)
    assert b.errors() == [] and a.errors()


def _wind_parameters(wind: WindProfile) -> dict:
    p = {"n_points": len(wind.east_breakpoints), "uniform_north": wind.uniform_north,
         "uniform_east": wind.uniform_east}
    for i, (x, vn, ve) in enumerate(zip(wind.east_breakpoints, wind.north_values,
                                        wind.east_values), start=1):
        p.update({f"east_bp_{i}": x, f"wind_north_bp_{i}": vn, f"wind_east_bp_{i}": ve})
    return p


def _plan_parameters(plan: FlightPlan) -> dict:
    p = {"n_segments": len(plan.segments)}
    for i, s in enumerate(plan.segments, start=1):
        p.update({f"seg_{i}_start": s.start, f"seg_{i}_duration": s.duration,
                  f"seg_{i}_turn_rate": s.turn_rate, f"seg_{i}_accel": s.accel})
    return p


def _aircraft_parameters(kw: dict) -> dict:
    rename = {"north": "initial_north", "east": "initial_east", "heading": "initial_heading",
              "airspeed": "initial_airspeed"}
    return {rename.get(k, k): v for k, v in kw.items()}


def test_all_four_fmus_in_one_process_reproduce_the_reference_run(fmus, open_instances):
    """Guidance, two aircraft, two wind fields and the flight plan, all loaded in this
    process and coupled like cosim.reference (Jacobi), give the reference's plain-model
    run: no FMU disturbs another."""
    case = scenario.load("fig2").case
    case = dataclasses.replace(case, stop_time=120.0)
    ref = reference.simulate_in_process(case).columns
    n, h = 9600, case.step
    assert len(ref["time"]) == n + 1
    g = open_instances(fmus["RendezvousGuidance"], "guidance")
    rec = open_instances(fmus["PointMassAircraft"], "receiver")
    tnk = open_instances(fmus["PointMassAircraft"], "tanker")
    w_rec = open_instances(fmus["WindField"], "wind_receiver")
    w_tnk = open_instances(fmus["WindField"], "wind_tanker")
    plan = open_instances(fmus["FlightPlan"], "plan")
    state = list(STATE_FIELDS) + ["turn_rate"]
    # Initialization Mode as FMI describes it: parameters, then the connected values
    # in the order of the dependencies (positions, winds, ground velocities, the
    # guidance's inputs, the commands), then the exit
    for inst, params in ((g, dataclasses.asdict(case.guidance)),
                         (rec, _aircraft_parameters(case.receiver)),
                         (tnk, _aircraft_parameters(case.tanker)),
                         (w_rec, _wind_parameters(case.wind)),
                         (w_tnk, _wind_parameters(case.wind)),
                         (plan, _plan_parameters(case.flight_plan))):
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(**params)
    for aircraft, wind in ((rec, w_rec), (tnk, w_tnk)):
        north, east = aircraft.get(["north", "east"])
        wind.set(north=north, east=east)
        wn, we = wind.get(["wind_north", "wind_east"])
        aircraft.set(wind_north=wn, wind_east=we)
    r, tk = rec.get(state), tnk.get(state)
    g.set(**{f"receiver_{f}": v for f, v in zip(STATE_FIELDS, r)},
          **{f"tanker_{f}": v for f, v in zip(STATE_FIELDS, tk)}, tanker_turn_rate=tk[6])
    cmd = g.get(["heading_rate_cmd", "acceleration_cmd"])
    rec.set(heading_rate_cmd=cmd[0], acceleration_cmd=cmd[1])
    pc = plan.get(["heading_rate_cmd", "acceleration_cmd"])
    tnk.set(heading_rate_cmd=pc[0], acceleration_cmd=pc[1])
    for inst in (g, rec, tnk, w_rec, w_tnk, plan):
        inst.slave.exitInitializationMode()
    for who, inst in (("receiver", rec), ("tanker", tnk)):     # the first row too
        assert_close(inst.get(list(case_mod.AIRCRAFT_RECORDED)),
                     [ref[f"{who}.{c}"][0] for c in case_mod.AIRCRAFT_RECORDED], what=who)
    guidance_cols = [c for c in case_mod.GUIDANCE_RECORDED if c != "mode"]
    assert_close(g.get(guidance_cols), [ref[f"guidance.{c}"][0] for c in guidance_cols],
                 what="guidance at t = 0")
    modes = set()
    for k in range(n):
        t = k * h
        r, tk = rec.get(state), tnk.get(state)
        cmd = g.get(["heading_rate_cmd", "acceleration_cmd"])
        wr, wt = w_rec.get(["wind_north", "wind_east"]), w_tnk.get(["wind_north", "wind_east"])
        pc = plan.get(["heading_rate_cmd", "acceleration_cmd"])
        g.set(**{f"receiver_{f}": v for f, v in zip(STATE_FIELDS, r)},
              **{f"tanker_{f}": v for f, v in zip(STATE_FIELDS, tk)}, tanker_turn_rate=tk[6])
        w_rec.set(north=r[0], east=r[1])
        w_tnk.set(north=tk[0], east=tk[1])
        rec.set(heading_rate_cmd=cmd[0], acceleration_cmd=cmd[1], wind_north=wr[0], wind_east=wr[1])
        tnk.set(heading_rate_cmd=pc[0], acceleration_cmd=pc[1], wind_north=wt[0], wind_east=wt[1])
        for inst in (g, rec, tnk, w_rec, w_tnk, plan):
            inst.step(t, h)
        j = k + 1
        for who, inst in (("receiver", rec), ("tanker", tnk)):
            assert_close(inst.get(list(case_mod.AIRCRAFT_RECORDED)),
                         [ref[f"{who}.{c}"][j] for c in case_mod.AIRCRAFT_RECORDED],
                         what=f"{who} step {k}")
        assert_close(g.get(guidance_cols), [ref[f"guidance.{c}"][j] for c in guidance_cols],
                     what=f"guidance step {k}")
        mode = g.slave.getInteger([g.fmu.vr["mode"]])[0]
        assert mode == ref["guidance.mode"][j]
        modes.add(mode)
    assert modes == {MODE_PN, MODE_PN_LOOKAHEAD}
    # the coupled aircraft are the plain aircraft: the receiver closed from 35 km
    assert ref["guidance.range"][-1] < 0.1 * ref["guidance.range"][1]
    for inst in (g, rec, tnk, w_rec, w_tnk, plan):
        assert inst.errors() == [], inst.slave.instanceName


# ------------------------------------------------------------------ bad input, crashes
def _good_inputs(trajectory):
    return trajectory[4000]


def _check_survived_lifecycle(out, n_steps_expected):
    statuses = [r["status"] for r in out["results"] if r["op"] in ("terminate", "free")]
    assert statuses == ["ok", "ok"]
    gets = [r["value"] for r in out["results"] if r["op"] == "get"]
    assert all(math.isfinite(v) for g in gets for v in g)
    steps = [r["status"] for r in out["results"] if r["op"] == "step"]
    assert len(steps) == n_steps_expected
    return steps, gets


BAD_INPUTS = [
    ({"receiver_north": float("nan")},
     "input receiver_north = nan is not finite; allowed range is any finite value"),
    ({"tanker_turn_rate": float("inf")},
     "input tanker_turn_rate = inf is not finite; allowed range is any finite value"),
    ({"tanker_heading": float("-inf"), "receiver_airspeed": float("nan")},
     "input tanker_heading = -inf is not finite; allowed range is any finite value"),
]


@pytest.mark.parametrize("bad, expected", BAD_INPUTS, ids=["-".join(c[0]) for c in BAD_INPUTS])
def test_non_finite_input_rejects_step_keeps_outputs_and_host_survives(fmus, runner, trajectory,
                                                                       bad, expected):
    fmu = fmus["RendezvousGuidance"]
    good = _good_inputs(trajectory)
    h = 0.25
    acts = [["load", "g", str(fmu.path), fmu.dir], ["init", "g"], ["exit", "g"],
            ["set", "g", good], ["step", "g", 0.0, h], ["get", "g", REAL_OUTPUTS],
            ["set", "g", bad], ["step", "g", h, h], ["step", "g", h, h], ["get", "g", REAL_OUTPUTS],
            ["set", "g", good], ["step", "g", h, h], ["get", "g", REAL_OUTPUTS],
            ["terminate", "g"], ["free", "g"]]
    out = run_actions(runner, acts)
    steps, gets = _check_survived_lifecycle(out, 4)
    assert steps == ["ok", FMI_DISCARD, FMI_DISCARD, "ok"]   # fmpy raised FMICallException twice
    assert gets[0] == gets[1]            # rejected steps leave the outputs as they were
    # the rejected steps did not advance the state: the retry equals a plain law that
    # saw the good state twice
    law = RendezvousGuidance()
    law.update(*_states(good), h)
    assert gets[2] == _plain_row(law.update(*_states(good), h))[0]
    errors = [m for s, m in out["messages"] if s == FMI_ERROR]
    assert any(expected in m for m in errors), errors
    for name, value in bad.items():     # every bad input is named, not only the first
        assert any(f"input {name} = {value!r}" in m for m in errors), (name, errors)


BAD_PARAMETERS = [
    ({"turn_rate_max": 0.0},
     "parameter turn_rate_max = 0.0 rad/s is out of range; allowed range is > 0 rad/s and <= 1 rad/s"),
    ({"turn_rate_max": -0.02},
     "parameter turn_rate_max = -0.02 rad/s is out of range; allowed range is > 0 rad/s and <= 1 rad/s"),
    ({"airspeed_min": 250.0},
     "guidance parameter airspeed_min = 250.0 m/s must be below airspeed_max = 243.84 m/s"),
    ({"airspeed_min": 200.0, "airspeed_max": 200.0},
     "guidance parameter airspeed_min = 200.0 m/s must be below airspeed_max = 200.0 m/s"),
    ({"gain_min": 60.0},
     "guidance parameter gain_min = 60.0 must be below gain_max = 50.0"),
    ({"standoff_behind": -10.0},
     "parameter standoff_behind = -10.0 m is out of range; allowed range is [0, 100000] m"),
    ({"kappa": float("nan")},
     "parameter kappa = nan is not finite; allowed range is > 0 and <= 1000"),
]


@pytest.mark.parametrize("params, expected", BAD_PARAMETERS,
                         ids=["-".join(f"{k}={v}" for k, v in c[0].items()) for c in BAD_PARAMETERS])
def test_bad_parameter_logs_rejects_steps_and_host_survives(fmus, runner, trajectory, params, expected):
    fmu = fmus["RendezvousGuidance"]
    acts = [["load", "g", str(fmu.path), fmu.dir], ["init", "g"], ["set", "g", params],
            ["set", "g", _good_inputs(trajectory)], ["exit", "g"], ["get", "g", REAL_OUTPUTS],
            ["step", "g", 0.0, 0.25], ["step", "g", 0.0, 0.25], ["get", "g", REAL_OUTPUTS],
            ["terminate", "g"], ["free", "g"]]
    out = run_actions(runner, acts)
    steps, gets = _check_survived_lifecycle(out, 2)
    # exitInitializationMode returns OK (pythonfmu 0.7 has no non-fatal error status
    # there); the problem is logged at once and every doStep is rejected
    assert out["results"][4]["op"] == "exit" and out["results"][4]["status"] == "ok"
    assert steps == [FMI_DISCARD, FMI_DISCARD]
    assert gets[0] == gets[1] == [0.0] * len(REAL_OUTPUTS)    # the outputs' start values
    errors = [m for s, m in out["messages"] if s == FMI_ERROR]
    assert any(expected in m for m in errors), errors
    assert any("initialization failed" in m for m in errors)
    assert sum("rejected: the instance was initialized with invalid parameters" in m
               for m in errors) == 2


# ------------------------------------------------------------- without the project
def test_guidance_fmu_runs_in_a_clean_environment_without_the_project(fmus, runner, clean_python,
                                                                      tmp_path, trajectory):
    py, root = clean_python
    fmu = fmus["RendezvousGuidance"]
    unzipped = tmp_path / "RendezvousGuidance"
    shutil.copytree(fmu.dir, unzipped)
    rows = trajectory[::COARSE][:200]
    h = COARSE * REC_STEP
    acts = [["load", "g", str(fmu.path), str(unzipped)], ["init", "g"],
            ["set", "g", {"kappa": 1.5}], ["exit", "g"]]
    for k, row in enumerate(rows):
        acts += [["set", "g", row], ["step", "g", k * h, h], ["get", "g", REAL_OUTPUTS]]
    acts += [["terminate", "g"], ["free", "g"]]
    out = run_actions(runner, acts, python=str(py), cwd=root, isolated=True)
    assert all(r["status"] == "ok" for r in out["results"]), \
        [r for r in out["results"] if r["status"] != "ok"][:3]
    # the law and pythonfmu came from inside the FMU, not from an installation
    assert out["guidance_fmu"] is not None and str(unzipped) in out["guidance_fmu"]
    assert out["pythonfmu"] is not None and str(unzipped) in out["pythonfmu"]
    law = RendezvousGuidance(GuidanceParams(kappa=1.5))
    gets = [r["value"] for r in out["results"] if r["op"] == "get"]
    assert len(gets) == len(rows)
    for k, (row, got) in enumerate(zip(rows, gets)):
        assert_close(got, _plain_row(law.update(*_states(row), h))[0], what=f"step {k}")


# ------------------------------------------------- the generated FMU variable tables
def _fmu_dir(fmus) -> Path:
    dirs = {fmus[n].path.parent for n in fmu_tables.FMU_ORDER}
    assert len(dirs) == 1
    return dirs.pop()


def test_fmu_tables_have_a_row_for_every_variable(fmus):
    for name in fmu_tables.FMU_ORDER:
        table = fmu_tables.variables_table(fmus[name].path)
        lines = table.splitlines()
        assert lines[0] == "| name | causality | unit | start | at the start time depends on | description |"
        cells = [[c.strip() for c in line.strip("|").split(" | ")] for line in lines[2:]]
        for v in fmus[name].md.modelVariables:
            family = [c for c in cells if c[0] == f"`{v.name}`"]
            if not family:   # a numbered family: `prefix{i}suffix` (i = a..b)
                family = [c for c in cells if c[0].startswith("`") and "{i}" in c[0]
                          and _family_member(c[0], v.name)]
            assert len(family) == 1, (name, v.name)
            row = family[0]
            assert row[1] == v.causality
            assert row[2] == (v.unit if v.type == "Real" else "-")
            if v.causality in ("parameter", "input") and "{i}" not in row[0]:
                assert row[3] == str(v.start)
            if v.causality == "output":
                inputs = {u.name for u in fmus[name].md.modelVariables
                          if u.causality == "input"}
                assert row[4] in ("parameters only", "every input") or \
                    {n.strip("`") for n in row[4].split(", ")} <= inputs, row[4]
            else:
                assert row[4] == ""
            description = v.description.replace("|", "\\|")
            assert row[5] == description or ("{i}" in row[5] and _family_member(
                row[5], description, code=False))
    # the guidance's description with '|' does not break its table row
    guidance = fmu_tables.variables_table(fmus["RendezvousGuidance"].path)
    row = next(line for line in guidance.splitlines() if line.startswith("| `speed_time_constant`"))
    assert row.count(" | ") == 5 and "floor \\|dV\\|/T" in row
    # what an output depends on at the start time, from InitialUnknowns
    plants = fmu_tables.variables_table(fmus["PointMassAircraft"].path).splitlines()
    assert "| `v_north` | output | m/s |  | `wind_north` |" in "\n".join(plants)
    assert "| `north` | output | m |  | parameters only |" in "\n".join(plants)
    assert "| `range` | output | m |  | every input |" in guidance


def _family_member(pattern_cell: str, text: str, code: bool = True) -> bool:
    import re

    pattern = pattern_cell
    bounds = (1, 10**9)
    if code:
        m = re.match(r"^`(.*)` \(i = (\d+)\.\.(\d+)\)$", pattern_cell)
        if not m:
            return False
        pattern, bounds = m.group(1), (int(m.group(2)), int(m.group(3)))
    regex = "^" + re.escape(pattern).replace(re.escape("{i}"), r"(\d+)") + "$"
    hit = re.match(regex, text)
    return bool(hit) and all(bounds[0] <= int(g) <= bounds[1] for g in hit.groups())


def test_update_document_replaces_only_the_marked_section(fmus, tmp_path):
    fmu_dir = _fmu_dir(fmus)
    section = fmu_tables.fmu_variables_section(fmu_dir)
    for name in fmu_tables.FMU_ORDER:
        assert f"## `{name}.fmu`" in section
        assert fmu_tables.variables_table(fmus[name].path) in section
    readme = tmp_path / "README.md"
    head = "# Project\n\nIntro text.\n\n## FMU variables\n\n"
    tail = "\n\n## Next section\n\nMore text.\n"
    readme.write_text(head + fmu_tables.START_MARKER + "\nstale table\n" + fmu_tables.END_MARKER + tail)
    assert fmu_tables.update_document(readme, fmu_dir) is True
    text = readme.read_text()
    assert text == head + fmu_tables.marked_section(section) + tail
    assert fmu_tables.current_section(text) == section
    assert fmu_tables.update_document(readme, fmu_dir) is False     # idempotent
    assert readme.read_text() == text
    for broken in ("no markers here\n", fmu_tables.END_MARKER + "\n" + fmu_tables.START_MARKER,
                   (fmu_tables.START_MARKER + "\n" + fmu_tables.END_MARKER + "\n") * 2):
        readme.write_text(broken)
        with pytest.raises(fmu_tables.MarkerError):
            fmu_tables.update_document(readme, fmu_dir)
        assert readme.read_text() == broken
    with pytest.raises(FileNotFoundError):
        fmu_tables.fmu_variables_section(tmp_path)


def test_documented_fmu_variables_match_the_built_fmus(fmus):
    """docs/fmu-variables.md's tables are exactly what the current FMUs generate;
    refresh them with ``rendezvous fmu-tables --doc docs/fmu-variables.md``."""
    doc = REPO / fmu_tables.DOCUMENT
    assert doc.is_file(), f"{fmu_tables.DOCUMENT} is missing"
    text = doc.read_text(encoding="utf-8")
    assert text.startswith("# FMU variables\n")
    assert fmu_tables.current_section(text) == fmu_tables.fmu_variables_section(_fmu_dir(fmus)), \
        f"{fmu_tables.DOCUMENT}'s FMU tables are stale: run rendezvous fmu-tables --doc {fmu_tables.DOCUMENT}"


def test_fmu_tables_command_line_check(fmus, tmp_path):
    from click.testing import CliRunner
    from cosim.cli import main as cli_main

    fmu_dir = _fmu_dir(fmus)
    doc = tmp_path / "fmu-variables.md"
    doc.write_text(f"# FMU variables\n\n{fmu_tables.START_MARKER}\n{fmu_tables.END_MARKER}\n")
    args = ["fmu-tables", "--fmus", str(fmu_dir), "--doc", str(doc)]
    run = lambda *extra: CliRunner().invoke(cli_main, args + list(extra))  # noqa: E731
    assert run("--check").exit_code == 1
    assert run().exit_code == 0
    assert run("--check").exit_code == 0
    # the former option names still work, and are not offered in --help
    old = CliRunner().invoke(cli_main, ["fmu-tables", "--fmu-dir", str(fmu_dir),
                                        "--readme", str(doc), "--check"])
    assert old.exit_code == 0, old.output
    help_text = CliRunner().invoke(cli_main, ["fmu-tables", "--help"]).output
    assert "--fmus" in help_text and "--doc" in help_text
    assert "--fmu-dir" not in help_text and "--readme" not in help_text
    doc.write_text("no markers\n")
    res = run()
    assert res.exit_code == 2
    assert "fmu-variables:start" in res.output


# --------------------------------- airspeed inputs and states, at the Python level
def _guidance_slave(tmp_path):
    from fmu_support import fmu_script

    RendezvousGuidanceSlave = fmu_script("rendezvous_guidance_fmu").RendezvousGuidanceSlave

    s = RendezvousGuidanceSlave(instance_name="g", resources=str(tmp_path))
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()      # with the start values: the airspeeds are > 0
    assert [m.msg for m in s.log_queue] == []
    return s


@pytest.mark.parametrize("name", ["receiver_airspeed", "tanker_airspeed"])
@pytest.mark.parametrize("value", [0.0, -204.0])
def test_zero_or_negative_airspeed_inputs_are_rejected(tmp_path, trajectory, name, value):
    s = _guidance_slave(tmp_path)
    vr = {n: s._meta[n].vr for n in INPUTS}
    row = trajectory[0]
    s.set_real([vr[n] for n in INPUTS], [row[n] for n in INPUTS])
    assert s.do_step(0.0, REC_STEP) is True
    before = s.get_real([s._meta[n].vr for n in REAL_OUTPUTS])
    s.set_real([vr[name]], [value])
    assert s.do_step(REC_STEP, REC_STEP) is False
    assert any(f"input {name} = {value!r} m/s is out of range; allowed range is > 0 m/s" in m.msg
               for m in s.log_queue), [m.msg for m in s.log_queue]
    assert s.get_real([s._meta[n].vr for n in REAL_OUTPUTS]) == before
    s.set_real([vr[name]], [trajectory[1][name]])
    assert s.do_step(REC_STEP, REC_STEP) is True


_TRACK = {"estimate": None, "time": 0.0, "last_validity": 0.0, "last_message": None,
          "wind_rate": [0.0, 0.0]}      # a tracker before its first message
_TRACKS = {"tanker_track": _TRACK, "receiver_track": _TRACK}


@pytest.mark.parametrize("model_state, message", [
    ({"engaged": True, "gain": 1e6, **_TRACKS}, "gain = 1000000.0 is out of range"),
    ({"engaged": 1, "gain": 3.0, **_TRACKS}, "engaged = 1 is not a boolean"),
    ({"gain": 3.0}, "not a guidance law state"),
    ({"engaged": True, "gain": 3.0, "turnback_phase": 9, "turnback_sense": 1, **_TRACKS},
     "is not a turn-back state"),
    ({"engaged": True, "gain": 3.0, "turnback_phase": 1, "spare": 0, **_TRACKS},
     "not a guidance law state"),
    ({"engaged": True, "gain": 3.0}, "not a guidance law state"),
    ({"engaged": True, "gain": 3.0, **dict(_TRACKS, tanker_track={"estimate": [1.0],
      "time": 0.0, "last_validity": 0.0})}, "not a state tracker state"),
])
def test_a_guidance_state_out_of_the_laws_range_is_rejected(tmp_path, model_state, message):
    s = _guidance_slave(tmp_path)
    state = s._get_fmu_state()
    state["model_state"] = model_state
    before = s._get_fmu_state()
    # FmuError of whichever copy of the base the slave uses (after an in-process FMU
    # load that is the FMU's bundled rendezvous_fmu_base)
    with pytest.raises(Exception, match=message) as failed:
        s._set_fmu_state(state)
    assert type(failed.value).__name__ == "FmuError" and failed.value.fmi_status == 3
    assert s._get_fmu_state() == before
