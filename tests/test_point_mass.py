import math
import subprocess
import sys
from pathlib import Path

import pytest

from plant_models import PointMassAircraft, sinc, wrap_heading

ROOT = Path(__file__).resolve().parents[1]


def fly(ac, n, dt, r=0.0, a=0.0, wn=0.0, we=0.0):
    for _ in range(n):
        ac.step(r, a, wn, we, dt)


def test_straight_flight_distance_north_and_east():
    ac = PointMassAircraft(heading=0.0, airspeed=200.0)
    fly(ac, 100, 0.5)
    assert ac.north == pytest.approx(200.0 * 50.0, rel=1e-12)
    assert ac.east == pytest.approx(0.0, abs=1e-9)

    ac = PointMassAircraft(north=10.0, east=-5.0, heading=math.pi / 2, airspeed=200.0)
    fly(ac, 10, 1.0)
    assert ac.north == pytest.approx(10.0, abs=1e-9)
    assert ac.east == pytest.approx(-5.0 + 2000.0, rel=1e-12)


def test_full_turn_returns_to_start_on_circle_of_radius_v_over_r():
    v = 200.0
    r = math.radians(2.0)
    ac = PointMassAircraft(heading=0.0, airspeed=v, turn_rate_max=r)
    dt = 0.7
    n_total = 180.0 / dt  # 360 deg at 2 deg/s = 180 s
    n = int(n_total)
    radius = v / r
    max_dist_from_centre_err = 0.0
    # clockwise turn from heading north: centre is due east at distance R.
    for _ in range(n):
        ac.step(r, 0.0, 0.0, 0.0, dt)
        d = math.hypot(ac.north - 0.0, ac.east - radius)
        max_dist_from_centre_err = max(max_dist_from_centre_err, abs(d - radius))
    # the chord integration is exact for a constant rate: points lie on the circle
    assert max_dist_from_centre_err < 1e-6
    # finish the last partial step
    ac.step(r, 0.0, 0.0, 0.0, 180.0 - n * dt)
    assert ac.north == pytest.approx(0.0, abs=1e-6)
    assert ac.east == pytest.approx(0.0, abs=1e-6)
    assert abs(wrap_heading(ac.heading)) < 1e-9
    assert ac.turn_rate == r


def test_step_size_independence_for_constant_rate_turn():
    a1 = PointMassAircraft(airspeed=210.0)
    a2 = PointMassAircraft(airspeed=210.0)
    fly(a1, 1, 60.0, r=0.02)
    fly(a2, 600, 0.1, r=0.02)
    assert a1.north == pytest.approx(a2.north, abs=1e-6)
    assert a1.east == pytest.approx(a2.east, abs=1e-6)


def test_turn_rate_lag_reaches_63_percent_at_tau():
    tau = 3.0
    ac = PointMassAircraft(turn_rate_tau=tau)
    r = 0.01
    dt = 0.01
    fly(ac, 300, dt, r=r)
    assert ac.turn_rate / r == pytest.approx(1.0 - math.exp(-1.0), rel=1e-9)
    fly(ac, 3000, dt, r=r)  # 33 s = 11 tau in total
    assert ac.turn_rate / r == pytest.approx(1.0 - math.exp(-11.0), rel=1e-9)


def test_accel_lag_reaches_63_percent_at_tau_independent_of_dt():
    for dt in (0.05, 0.5, 2.0):
        ac = PointMassAircraft(accel_tau=2.0)
        fly(ac, int(round(2.0 / dt)), dt, a=0.5)
        assert ac.accel / 0.5 == pytest.approx(1.0 - math.exp(-1.0), rel=1e-9)


def test_zero_tau_tracks_perfectly():
    ac = PointMassAircraft()
    ac.step(0.01, -0.3, 0.0, 0.0, 0.1)
    assert ac.turn_rate == 0.01
    assert ac.accel == -0.3


def test_commands_are_clamped_to_limits():
    ac = PointMassAircraft(turn_rate_max=0.03, accel_max=0.5)
    ac.step(1.0, 10.0, 0.0, 0.0, 1.0)
    assert ac.turn_rate == 0.03
    assert ac.accel == 0.5
    assert ac.heading == pytest.approx(0.03)
    ac.step(-1.0, -10.0, 0.0, 0.0, 1.0)
    assert ac.turn_rate == -0.03
    assert ac.accel == -0.5


def test_airspeed_limits_hold():
    ac = PointMassAircraft(airspeed=240.0, accel_max=1.0, airspeed_max=243.84)
    fly(ac, 10, 1.0, a=1.0)
    assert ac.airspeed == 243.84
    assert ac.accel == 0.0  # pushing further is zeroed
    ac.step(0.0, -1.0, 0.0, 0.0, 1.0)
    assert ac.airspeed == pytest.approx(242.84)
    ac = PointMassAircraft(airspeed=185.0, accel_max=1.0)
    fly(ac, 10, 1.0, a=-1.0)
    assert ac.airspeed == 182.88
    assert ac.accel == 0.0


def test_limit_crossed_mid_step_reports_realized_accel():
    ac = PointMassAircraft(airspeed=243.0, accel_max=2.0)
    ac.step(0.0, 2.0, 0.0, 0.0, 1.0)
    assert ac.airspeed == 243.84
    assert ac.accel == pytest.approx(0.84)


def test_speed_change_distance_uses_mean_airspeed():
    ac = PointMassAircraft(airspeed=200.0, accel_max=1.0)
    ac.step(0.0, 1.0, 0.0, 0.0, 10.0)
    assert ac.airspeed == pytest.approx(210.0)
    assert ac.north == pytest.approx(2050.0)


def test_ground_velocity_is_air_velocity_plus_wind():
    ac = PointMassAircraft(heading=math.radians(30.0), airspeed=200.0)
    ac.step(0.0, 0.0, 5.0, -12.0, 2.0)
    assert ac.v_north == pytest.approx(200.0 * math.cos(math.radians(30)) + 5.0)
    assert ac.v_east == pytest.approx(200.0 * math.sin(math.radians(30)) - 12.0)
    assert ac.groundspeed == pytest.approx(math.hypot(ac.v_north, ac.v_east))
    assert ac.north == pytest.approx(2.0 * (200.0 * math.cos(math.radians(30)) + 5.0))
    assert ac.east == pytest.approx(2.0 * (200.0 * math.sin(math.radians(30)) - 12.0))
    out = ac.outputs()
    assert set(out) == {
        "north", "east", "v_north", "v_east", "heading", "airspeed",
        "groundspeed", "turn_rate", "accel",
    }
    assert out["v_north"] == ac.v_north and out["groundspeed"] == ac.groundspeed


def test_initial_wind_sets_initial_ground_velocity():
    ac = PointMassAircraft(heading=0.0, airspeed=200.0, wind_north=-10.0, wind_east=3.0)
    assert ac.v_north == 190.0
    assert ac.v_east == pytest.approx(3.0)


def test_heading_wraps_to_minus_pi_pi():
    ac = PointMassAircraft(heading=math.radians(179.0), turn_rate_max=0.1)
    ac.step(0.1, 0.0, 0.0, 0.0, 1.0)
    assert -math.pi <= ac.heading < math.pi
    assert ac.heading == pytest.approx(math.radians(179.0) + 0.1 - 2 * math.pi)
    assert wrap_heading(math.pi) == -math.pi
    assert wrap_heading(-math.pi) == -math.pi
    assert wrap_heading(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_heading(-1e-20) == -1e-20
    for x in (-7.0, -1e-17, 0.0, 1e-17, 3.14159, 100.0, -100.0):
        w = wrap_heading(x)
        assert -math.pi <= w < math.pi
        assert math.cos(w) == pytest.approx(math.cos(x))
        assert math.sin(w) == pytest.approx(math.sin(x), abs=1e-12)
    assert PointMassAircraft(heading=math.pi).heading == -math.pi


def test_sinc():
    assert sinc(0.0) == 1.0
    for x in (1e-12, 1e-6, 9.9e-5, 1e-4, 1e-3, 0.5, 2.0):
        assert sinc(x) == pytest.approx(math.sin(x) / x, rel=1e-15)
        assert sinc(-x) == sinc(x)


def test_state_round_trip_is_exact():
    ac = PointMassAircraft(turn_rate_tau=2.0, accel_tau=1.5)
    for k in range(50):
        ac.step(0.02 * math.sin(k), 0.3 * math.cos(k), 1.0, -2.0, 0.3)
    saved = ac.get_state()
    assert all(isinstance(v, float) for v in saved.values())
    ref = []
    for k in range(50):
        ac.step(0.02, -0.2, 3.0, 1.0, 0.3)
        ref.append(ac.outputs())
    ac.set_state(saved)
    assert ac.get_state() == saved
    for k in range(50):
        ac.step(0.02, -0.2, 3.0, 1.0, 0.3)
        assert ac.outputs() == ref[k]
    # state is a copy, not a view
    saved["north"] = 1e9
    assert ac.north != 1e9


def test_set_state_rejects_incomplete_state():
    ac = PointMassAircraft()
    with pytest.raises(ValueError, match="missing"):
        ac.set_state({"north": 0.0})


def test_reset_returns_to_initial_state():
    ac = PointMassAircraft(north=5.0, east=6.0, heading=1.0, airspeed=220.0, turn_rate_tau=1.0)
    initial = ac.get_state()
    out0 = ac.outputs()
    fly(ac, 20, 1.0, r=0.03, a=0.5, wn=4.0)
    assert ac.get_state() != initial
    ac.reset()
    assert ac.get_state() == initial
    assert ac.outputs() == out0


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"airspeed": -5.0}, "airspeed"),
        ({"airspeed": 300.0}, "airspeed"),
        ({"turn_rate_max": 0.0}, "turn_rate_max"),
        ({"accel_max": -1.0}, "accel_max"),
        ({"airspeed_min": 250.0, "airspeed": 250.0}, "airspeed_max"),
        ({"airspeed_min": -1.0}, "airspeed_min"),
        ({"turn_rate_tau": -0.1}, "turn_rate_tau"),
        ({"accel_tau": float("inf")}, "accel_tau"),
        ({"north": float("nan")}, "north"),
        ({"wind_east": float("nan")}, "wind_east"),
    ],
)
def test_constructor_validation_names_parameter(kwargs, field):
    with pytest.raises(ValueError) as exc:
        PointMassAircraft(**kwargs)
    msg = str(exc.value)
    assert msg.startswith(field + " = ")
    value = kwargs.get(field)
    if value is not None and math.isfinite(value):
        assert repr(float(value)) in msg
    assert "range" in msg or "finite" in msg


def test_airspeed_out_of_range_message_gives_range():
    with pytest.raises(ValueError) as exc:
        PointMassAircraft(airspeed=-5.0)
    assert "-5.0" in str(exc.value) and "182.88" in str(exc.value) and "243.84" in str(exc.value)


@pytest.mark.parametrize("index, name", [(0, "heading_rate_cmd"), (1, "acceleration_cmd"),
                                         (2, "wind_north"), (3, "wind_east"), (4, "dt")])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_step_rejects_non_finite_inputs_without_changing_state(index, name, bad):
    ac = PointMassAircraft()
    ac.step(0.01, 0.1, 0.0, 0.0, 1.0)
    before = ac.get_state()
    args = [0.01, 0.1, 0.0, 0.0, 1.0]
    args[index] = bad
    with pytest.raises(ValueError, match=name):
        ac.step(*args)
    assert ac.get_state() == before


@pytest.mark.parametrize("dt", [0.0, -1.0])
def test_step_rejects_non_positive_dt(dt):
    ac = PointMassAircraft()
    with pytest.raises(ValueError, match="dt"):
        ac.step(0.0, 0.0, 0.0, 0.0, dt)


def test_import_plant_models_loads_no_third_party_module():
    code = (
        "import sys\n"
        "before = set(sys.modules)\n"
        "import plant_models\n"
        "new = set(sys.modules) - before\n"
        "std = set(sys.stdlib_module_names)\n"
        "third = sorted(m for m in new if m.split('.')[0] not in std and m.split('.')[0] != 'plant_models')\n"
        "print(repr(third))\n"
        "print(repr(sorted(m for m in new if m.startswith('plant_models'))))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    lines = res.stdout.strip().splitlines()
    assert lines[0] == "[]", res.stdout
    assert "plant_models.point_mass" in lines[1]


def test_step_accepts_ints_and_float_subclasses_as_the_plain_check_did():
    """The fast input check takes plain floats only; anything else goes the checked
    way and gives the same state."""
    import numpy as np
    a, b, c = (PointMassAircraft(0.0, 0.0, 0.3, 200.0) for _ in range(3))
    a.step(0.01, 0.1, 5.0, -2.0, 0.5)
    b.step(np.float64(0.01), np.float64(0.1), np.float64(5.0), np.float64(-2.0), 0.5)
    c.step(0.01, 0.1, 5, -2, 0.5)
    assert a.get_state() == b.get_state() == c.get_state()
    assert all(type(v) is float for v in c.get_state().values())


@pytest.mark.parametrize("name, index", [("heading_rate_cmd", 0), ("acceleration_cmd", 1),
                                         ("wind_north", 2), ("wind_east", 3), ("dt", 4)])
@pytest.mark.parametrize("bad", [math.nan, math.inf, "x"])
def test_step_names_the_bad_input_and_keeps_the_state(name, index, bad):
    ac = PointMassAircraft(0.0, 0.0, 0.3, 200.0)
    before = ac.get_state()
    args = [0.01, 0.1, 5.0, -2.0, 0.5]
    args[index] = bad
    with pytest.raises(ValueError, match=name):
        ac.step(*args)
    assert ac.get_state() == before


def test_step_with_finite_inputs_whose_sum_overflows():
    ac = PointMassAircraft(0.0, 0.0, 0.3, 200.0)
    ac.step(0.0, 0.0, 1e308, 1e308, 0.5)
    assert math.isfinite(ac.north) and math.isfinite(ac.east)


def test_a_snapshot_restores_the_state_and_the_flight_continues_identically():
    """snapshot()/restore() (the FMU's per-step undo) hold what get_state holds."""
    ac = PointMassAircraft(north=10.0, east=-5.0, heading=0.4, airspeed=210.0,
                           turn_rate_tau=2.0, accel_tau=3.0)
    fly(ac, 50, 0.0125, r=0.02, a=0.3, wn=4.0, we=-2.0)
    before = ac.get_state()
    snap = ac.snapshot()
    twin = PointMassAircraft(north=0.0, east=0.0, heading=0.0, airspeed=210.0,
                             turn_rate_tau=2.0, accel_tau=3.0)
    twin.set_state(before)
    fly(ac, 30, 0.0125, r=-0.03, a=-0.5, wn=1.0, we=1.0)
    assert ac.get_state() != before
    ac.restore(snap)
    assert ac.get_state() == before
    fly(ac, 40, 0.0125, r=0.01, a=0.2, wn=3.0, we=0.5)
    fly(twin, 40, 0.0125, r=0.01, a=0.2, wn=3.0, we=0.5)
    assert ac.outputs() == twin.outputs()
