"""JSBSimAircraft.fmu through fmpy: model description, equivalence with the plain
wrapper, reset, independent instances, exact state, and the error cases (in a
subprocess, whose survival is the test)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import zipfile

import pytest

pytest.importorskip("fmpy")
pytest.importorskip("jsbsim")

from fmpy.validation import validate_fmu  # noqa: E402
from fmu_support import (FMI_DISCARD, FMI_ERROR, POINT_MASS_PORTS, Instance,  # noqa: E402
                         fmu_script, run_actions)

from plant_models.jsbsim_aircraft import OUTPUT_KEYS, JSBSimAircraft  # noqa: E402

H = 1.0 / 80.0
DEG = math.pi / 180.0
EXTRA = {"altitude": "m", "bank": "rad", "pitch": "rad", "alpha": "rad", "beta": "rad",
         "throttle": "1", "yaw": "rad"}
OUTS = list(POINT_MASS_PORTS)[4:] + list(EXTRA)
F16 = {"aircraft": 1, "initial_north": 1000.0, "initial_east": -2000.0,
       "initial_heading": 0.5, "initial_airspeed": 228.6, "initial_altitude": 7315.2}
B737 = {"aircraft": 2, "initial_heading": -1.0, "initial_airspeed": 204.216}


@pytest.fixture(scope="module")
def built(fmus):
    """The session's JSBSimAircraft and PointMassAircraft FMUs (conftest)."""
    return {n: fmus[n] for n in ("JSBSimAircraft", "PointMassAircraft")}


@pytest.fixture
def jsb(built):
    return built["JSBSimAircraft"]


def commands(k):
    """A command and wind schedule: turns both ways, speed changes, a wind shift."""
    t = k * H
    rate = 2.0 * DEG if t < 4.0 else (-1.0 * DEG if t < 8.0 else 0.0)
    accel = 0.6 if t < 6.0 else -0.3
    wind = (5.0, -3.0) if t < 5.0 else (-8.0, 2.0)
    return rate, accel, wind


def fmu_run(inst, params, steps, start=0):
    rows = []
    for k in range(start, start + steps):
        r, a, (wn, we) = commands(k)
        inst.set(heading_rate_cmd=r, acceleration_cmd=a, wind_north=wn, wind_east=we)
        inst.step(k * H, H)
        rows.append(inst.get(OUTS))
    return rows


def plain(params):
    model = {1: "f16", 2: "737"}[params["aircraft"]]
    names = {"initial_north": "north", "initial_east": "east", "initial_heading": "heading",
             "initial_airspeed": "airspeed", "initial_altitude": "altitude"}
    return JSBSimAircraft(model, **{names[k]: v for k, v in params.items() if k in names})


def plain_run(ac, steps):
    rows = []
    for k in range(steps):
        r, a, (wn, we) = commands(k)
        ac.step(r, a, wn, we, H)
        o = ac.outputs()
        rows.append([o[n] for n in OUTS])
    return rows


# ------------------------------------------------------------ model description
def test_validation_is_clean_and_the_interface_is_the_point_mass_one_plus_6dof(jsb, built):
    assert validate_fmu(str(jsb.path)) == []
    v = jsb.vars
    for name, (causality, unit) in POINT_MASS_PORTS.items():
        assert (v[name].causality, v[name].unit) == (causality, unit), name
        pm = built["PointMassAircraft"].vars[name]
        assert (pm.causality, pm.unit) == (causality, unit), name
    for name, unit in EXTRA.items():
        assert (v[name].causality, v[name].unit) == ("output", unit), name
    assert v["aircraft"].type == "Integer" and v["aircraft"].causality == "parameter"
    assert "1 = f16" in v["aircraft"].description and "2 = 737" in v["aircraft"].description
    assert (v["aircraft"].min, v["aircraft"].max) == ("1", "2")
    for gain in ("turn_ki", "bank_rate_max", "altitude_time_constant", "speed_time_constant"):
        assert v[gain].causality == "parameter" and v[gain].description.startswith("Autopilot")
    assert jsb.md.coSimulation.canGetAndSetFMUstate
    assert jsb.md.coSimulation.canSerializeFMUstate


def test_every_fmu_bundles_plant_models_whole_and_only_the_jsbsim_fmu_imports_jsbsim(
        jsb, built, tmp_path):
    """In one process the first FMU's copy of a bundled package serves every FMU (a
    regular install puts the FMU's resources first on sys.path): so the point-mass
    FMU carries the whole plant_models, JSBSim wrapper included, and the build makes
    sure nothing it runs imports that wrapper (which needs jsbsim)."""
    from fmus import build

    def bundled(fmu):
        with zipfile.ZipFile(fmu.path) as zf:
            return {n for n in zf.namelist() if n.startswith("resources/plant_models/")}
    pm = bundled(built["PointMassAircraft"])
    assert "resources/plant_models/jsbsim_aircraft.py" in pm
    assert pm == bundled(jsb)
    # a point-mass script that imported the wrapper would not build
    spec = build.FmuSpec("PointMassAircraft", "point_mass_aircraft_fmu.py")
    stage = tmp_path / "stage"
    (stage / "plant_models").mkdir(parents=True)
    for f in ("__init__.py", "jsbsim_aircraft.py", "point_mass.py"):
        (stage / "plant_models" / f).write_text(
            (build._package_dir("plant_models") / f).read_text())
    script = stage / "bad_fmu.py"
    script.write_text("from plant_models.jsbsim_aircraft import MODEL_CODES\n")
    with pytest.raises(build.BuildError, match="plant_models.jsbsim_aircraft"):
        build._inert_modules(stage, script, spec)
    script.write_text("from plant_models import point_mass\n")
    assert build._inert_modules(stage, script, spec) == {"plant_models/jsbsim_aircraft.py"}


# ------------------------------------------------------------------ behaviour
def test_the_fmu_reproduces_the_plain_wrapper_bit_for_bit(jsb, open_instances):
    inst = open_instances(jsb)
    inst.initialize(F16)
    ac = plain(F16)
    assert inst.get(OUTS) == [ac.outputs()[n] for n in OUTS]
    assert fmu_run(inst, F16, 800) == plain_run(ac, 800)
    assert inst.errors() == []
    assert set(OUTS) <= set(OUTPUT_KEYS)


def test_reset_repeats_the_run(jsb, open_instances):
    inst = open_instances(jsb)
    inst.initialize(B737)
    first = fmu_run(inst, B737, 400)
    inst.slave.reset()
    inst.initialize(B737)
    assert fmu_run(inst, B737, 400) == first


def test_two_instances_in_one_process_are_independent(jsb, open_instances):
    a, b = open_instances(jsb, "receiver"), open_instances(jsb, "tanker")
    a.initialize(F16)
    b.initialize(B737)
    rows_a, rows_b = [], []
    for k in range(400):
        rows_a += fmu_run(a, F16, 1, start=k)
        rows_b += fmu_run(b, B737, 1, start=k)
    assert rows_a == plain_run(plain(F16), 400)
    assert rows_b == plain_run(plain(B737), 400)


def test_state_get_set_and_serialize_are_exact(jsb, open_instances):
    inst = open_instances(jsb)
    inst.initialize(F16)
    fmu_run(inst, F16, 300)
    state = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(state)
    later = fmu_run(inst, F16, 300, start=300)
    inst.slave.setFMUstate(state)                  # back to t = 3.75 s
    assert fmu_run(inst, F16, 300, start=300) == later
    inst.slave.freeFMUstate(state)
    other = open_instances(jsb, "copy")
    other.initialize(F16)
    restored = other.slave.deSerializeFMUstate(blob)
    other.slave.setFMUstate(restored)
    other.slave.freeFMUstate(restored)
    assert fmu_run(other, F16, 300, start=300) == later
    assert inst.errors() == [] and other.errors() == []


# ---------------------------------------------------------------- error cases
def _actions(fmu, params, steps=2, h=H):
    acts = [["load", "a", str(fmu.path), fmu.dir], ["init", "a"], ["set", "a", params],
            ["exit", "a"]]
    acts += [["step", "a", k * h, h] for k in range(steps)]
    acts += [["get", "a", ["airspeed", "altitude"]], ["terminate", "a"], ["free", "a"]]
    return acts


@pytest.mark.parametrize("params, message", [
    ({"aircraft": 1, "initial_airspeed": 260.0}, "initial_airspeed = 260.0 m/s is out of range"),
    ({"aircraft": 3}, "aircraft = 3 is out of range"),
    ({"aircraft": 2, "initial_altitude": 20000.0, "initial_airspeed": 200.0,
      "airspeed_min": 150.0}, "JSBSim trim failed for the 737 at altitude 65617 ft"),
    ({"aircraft": 1, "bank_rate_max": 0.0}, "bank_rate_max = 0.0 rad/s is out of range"),
])
def test_bad_parameters_give_an_error_log_and_discard_and_the_host_survives(
        jsb, runner, params, message):
    out = run_actions(runner, _actions(jsb, params))
    statuses = [r["status"] for r in out["results"]]
    assert statuses[:4] == ["ok"] * 4
    assert statuses[4:6] == [FMI_DISCARD, FMI_DISCARD]
    assert statuses[6:] == ["ok"] * 3
    errors = [m for s, m in out["messages"] if s == FMI_ERROR]
    assert any(message in m for m in errors), errors
    assert out["results"][6]["value"] == [228.6, 7620.0]    # start values, finite


def test_a_step_that_is_not_a_whole_number_of_jsbsim_steps_is_discarded(jsb, runner):
    out = run_actions(runner, _actions(jsb, {"aircraft": 1}, steps=1, h=1.0 / 120.0))
    assert out["results"][4]["status"] == FMI_DISCARD
    assert any("not a whole number of JSBSim steps" in m for _, m in out["messages"])


def test_the_fmu_prints_nothing_and_writes_nothing_into_the_working_directory(
        jsb, runner, tmp_path):
    acts = _actions(jsb, B737, steps=160)
    proc = subprocess.run([sys.executable, str(runner)], input=json.dumps({"actions": acts}),
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 2 and lines[-1] == "SURVIVED", proc.stdout[:2000]
    assert proc.stderr == ""
    assert list(tmp_path.iterdir()) == []
    result = json.loads(lines[0])
    assert all(r["status"] == "ok" for r in result["results"])


# ------------------------------------------ limits, at the Python level (no FMU build)
def _slave_class():
    """The JSBSimAircraft FMU script's module, imported as its bridge does."""
    return fmu_script("jsbsim_aircraft_fmu")


def _slave(tmp_path, params):
    module = _slave_class()
    s = module.JSBSimAircraftSlave(instance_name="t", resources=str(tmp_path))
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    for name, v in params.items():
        meta = s._meta[name]
        (s.set_integer if meta.kind == "integer" else s.set_real)([meta.vr], [v])
    s.exit_initialization_mode()
    return s


def _messages(s):
    return [m.msg for m in s.log_queue]


@pytest.mark.parametrize("name, value, allowed", [
    ("initial_north", 2e7, "[-9900000, 9900000] m"),
    ("initial_north", -9.95e6, "[-9900000, 9900000] m"),
    ("initial_east", 2.01e7, "[-20000000, 20000000] m"),
])
def test_positions_where_the_frame_wraps_are_rejected_parameters(tmp_path, name, value, allowed):
    s = _slave(tmp_path, {"aircraft": 1, name: value})
    assert any(f"parameter {name} = {value!r} m is out of range; allowed range is {allowed}"
               in m for m in _messages(s)), _messages(s)
    assert s.do_step(0.0, H) is False


def test_the_largest_positions_come_back_unwrapped(tmp_path):
    module = _slave_class()
    s = _slave(tmp_path, {"aircraft": 1, "initial_north": module.NORTH_RANGE,
                          "initial_east": -module.EAST_RANGE, "frame_altitude": -300.0})
    names = ["north", "east"]
    assert s.get_real([s._meta[n].vr for n in names]) == [module.NORTH_RANGE,
                                                         -module.EAST_RANGE]


def test_the_scenario_positions_are_inside_the_ones_the_6dof_fmu_takes():
    from cosim.scenario import EAST_FT, NORTH_FT
    from cosim.units import FT

    module = _slave_class()
    assert -module.NORTH_RANGE <= NORTH_FT.low * FT and NORTH_FT.high * FT <= module.NORTH_RANGE
    assert -module.EAST_RANGE <= EAST_FT.low * FT and EAST_FT.high * FT <= module.EAST_RANGE


@pytest.mark.parametrize("start, heading, what", [
    ({"initial_north": 9.9e6 - 100.0}, 0.0, "north position"),
    ({"initial_east": 2.0e7 - 100.0}, math.pi / 2, "east position"),
])
def test_a_step_that_leaves_the_frame_is_discarded_and_the_state_kept(tmp_path, start, heading,
                                                                      what):
    s = _slave(tmp_path, dict(start, aircraft=1, initial_heading=heading))
    before = json.dumps(s._get_fmu_state(), sort_keys=True)
    outputs = s.get_real([s._meta[n].vr for n in OUTS])
    assert s.do_step(0.0, 1.0) is False
    assert any(f"the aircraft's {what}" in m and "left the frame's range" in m
               for m in _messages(s)), _messages(s)
    assert s.get_real([s._meta[n].vr for n in OUTS]) == outputs
    assert json.dumps(s._get_fmu_state(), sort_keys=True) == before
    assert s.do_step(0.0, 0.25) is True          # 57 m: still inside


def test_a_wrap_within_one_step_is_detected():
    module = _slave_class()
    module.check_position(9.0e6, 1.99e7, 1.99e7 - 500.0)
    with pytest.raises(ValueError, match="jumped"):
        module.check_position(0.0, -1.99e7, 1.99e7)


def test_a_step_above_the_maximum_step_size_is_discarded_at_once(tmp_path):
    import time

    s = _slave(tmp_path, {"aircraft": 1})
    t0 = time.perf_counter()
    assert s.do_step(0.0, 1e9) is False
    assert time.perf_counter() - t0 < 0.5
    assert any("communicationStepSize = 1000000000.0 s is above this FMU's maximum step size "
               "max_step_size = 10 s" in m for m in _messages(s)), _messages(s)
    assert s.do_step(0.0, 10.0) is True
