"""The assembled guidance law: interface, limits, errors, state."""

import dataclasses
import json
import math
import subprocess
import sys

import pytest
from hypothesis import given, settings, strategies as st

from guidance_fmu import (MODE_PN_LOOKAHEAD, MODE_REORIENT, PARAMETERS, AircraftState,
                          GuidanceParams, NonFiniteInputError, RendezvousGuidance)

POS = st.floats(-1e8, 1e8)
VEL = st.floats(-1e4, 1e4)
ANGLE = st.floats(-100.0, 100.0)
SPEED = st.floats(0.0, 1e4)


def aircraft(turn=st.just(0.0)):
    return st.builds(AircraftState, POS, POS, VEL, VEL, ANGLE, SPEED, turn)


@settings(max_examples=300, deadline=None)
@given(rec=aircraft(), tnk=aircraft(st.floats(-10.0, 10.0)), dt=st.floats(1e-4, 10.0),
       engaged=st.booleans(), gain=st.floats(2.0, 50.0))
def test_any_finite_input_gives_finite_commands_within_limits(rec, tnk, dt, engaged, gain):
    law = RendezvousGuidance()
    law.set_state({"engaged": engaged, "gain": gain})
    for _ in range(3):
        out = law.update(rec, tnk, dt)
        for f in dataclasses.fields(out):
            assert math.isfinite(getattr(out, f.name)), f.name
        p = law.params
        assert abs(out.heading_rate_cmd) <= p.turn_rate_max
        assert abs(out.acceleration_cmd) <= p.accel_max
        assert p.gain_min <= law.gain <= p.gain_max


@pytest.mark.parametrize("rec, tnk", [
    # co-located, same velocity
    (AircraftState(0, 0, 200, 0, math.pi / 2, 200), AircraftState(0, 0, 200, 0, math.pi / 2, 200)),
    # co-located, opposite headings
    (AircraftState(5, 5, -200, 0, -math.pi / 2, 200), AircraftState(5, 5, 200, 0, math.pi / 2, 200)),
    # zero speeds everywhere
    (AircraftState(0, 0, 0, 0, 0, 0), AircraftState(0, 0, 0, 0, 0, 0, 0.1)),
    # huge range, headings across +/-180
    (AircraftState(1e9, -1e9, 0, -200, math.pi, 200), AircraftState(0, 0, 0, 200, -math.pi, 200)),
])
def test_degenerate_geometries(rec, tnk):
    law = RendezvousGuidance(GuidanceParams(standoff_behind=30.0))
    out = law.update(rec, tnk, 0.0125)
    assert all(math.isfinite(v) for v in dataclasses.asdict(out).values())


@pytest.mark.parametrize("who, field", [("receiver", "north"), ("receiver", "v_east"),
                                        ("tanker", "heading"), ("tanker", "turn_rate")])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_named(who, field, bad):
    good = AircraftState(0, -1000, 0, 200, math.pi / 2, 200, 0.0)
    rec = dataclasses.replace(good, **{field: bad}) if who == "receiver" else good
    tnk = dataclasses.replace(good, **{field: bad}) if who == "tanker" else good
    law = RendezvousGuidance()
    before = law.get_state()
    with pytest.raises(NonFiniteInputError, match=rf"{who}\.{field}"):
        law.update(rec, tnk, 0.0125)
    assert law.get_state() == before


def test_bad_step_and_parameters_are_named():
    law = RendezvousGuidance()
    s = AircraftState(0, 0, 200, 0, 0, 200)
    with pytest.raises(ValueError, match="dt"):
        law.update(s, s, 0.0)
    with pytest.raises(ValueError, match=r"turn_rate_max = -1.*allowed"):
        GuidanceParams(turn_rate_max=-1.0)
    with pytest.raises(ValueError, match="airspeed_min"):
        GuidanceParams(airspeed_min=300.0, airspeed_max=200.0)
    with pytest.raises(ValueError, match="kappa = nan"):
        GuidanceParams(kappa=math.nan)


def test_every_parameter_documented_with_unit_and_default():
    names = {f.name for f in dataclasses.fields(GuidanceParams)}
    assert names == {p.name for p in PARAMETERS}
    defaults = GuidanceParams()
    for p in PARAMETERS:
        assert p.unit and p.description
        assert getattr(defaults, p.name) == p.default
    assert defaults.turn_rate_max == pytest.approx(math.radians(2.0))
    assert defaults.accel_max == pytest.approx(2.0 * 0.3048)
    assert (defaults.airspeed_min, defaults.airspeed_max) == pytest.approx((182.88, 243.84))


def test_state_round_trip_reproduces_outputs():
    rec = AircraftState(4000.0, -11000.0, 10.0, 228.0, math.radians(88.0), 228.6)
    tnk = AircraftState(0.0, 0.0, 204.0, 0.0, 0.0, 204.2, math.radians(1.5))
    law = RendezvousGuidance()
    for _ in range(50):
        law.update(rec, tnk, 0.0125)
    saved = json.loads(json.dumps(law.get_state()))   # a plain, serialisable dict
    first = [law.update(rec, tnk, 0.0125) for _ in range(20)]
    law.set_state(saved)
    again = [law.update(rec, tnk, 0.0125) for _ in range(20)]
    assert first == again
    law.reset()
    assert law.get_state() == RendezvousGuidance().get_state()


def test_modes_reorient_then_lookahead():
    # behind the tanker but flying away from it: must reorient first
    rec = AircraftState(-10000.0, 0.0, -200.0, 0.0, math.pi, 200.0)
    tnk = AircraftState(0.0, 0.0, 200.0, 0.0, 0.0, 200.0)
    out = RendezvousGuidance().update(rec, tnk, 0.0125)
    assert out.mode == MODE_REORIENT and abs(out.heading_rate_cmd) == pytest.approx(math.radians(2))
    # in trail, close: PN on the look-ahead point, aim point ahead at the distance
    rec = AircraftState(-300.0, 0.0, 204.0, 0.0, 0.0, 204.0)
    law = RendezvousGuidance()
    out = law.update(rec, tnk, 0.0125)
    assert out.mode == MODE_PN_LOOKAHEAD
    assert math.hypot(out.aim_north - rec.north, out.aim_east - rec.east) == pytest.approx(
        law.params.lookahead_distance)
    assert out.t_hat == pytest.approx(0.0, abs=1e-9)


def test_standoff_moves_the_aim_point_behind():
    tnk = AircraftState(0.0, 0.0, 0.0, 200.0, math.pi / 2, 200.0)   # flying east
    rec = AircraftState(0.0, -5000.0, 0.0, 200.0, math.pi / 2, 200.0)
    out = RendezvousGuidance(GuidanceParams(standoff_behind=100.0)).update(rec, tnk, 0.0125)
    assert out.range == pytest.approx(4900.0)
    assert out.rz_east == pytest.approx(-100.0) and out.rz_north == pytest.approx(0.0, abs=1e-9)


def test_importing_the_law_loads_no_third_party_module():
    code = (
        "import sys, sysconfig\n"
        "before = set(sys.modules)\n"
        "import guidance_fmu, guidance_fmu.law\n"
        "stdlib = set(sys.stdlib_module_names)\n"
        "new = {m.split('.')[0] for m in set(sys.modules) - before}\n"
        "print(sorted(m for m in new if m not in stdlib and m != 'guidance_fmu'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
