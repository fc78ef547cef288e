"""Velocity controller, Eqs. (15)-(21)."""

import math

import pytest
from hypothesis import given, strategies as st

from guidance_fmu import velocity


@given(v_r=st.floats(100.0, 400.0), excess=st.floats(0.1, 100.0),
       s=st.floats(10.0, 1e5), t=st.floats(0.0, 1e3))
def test_eq21_reduces_to_constant_deceleration(v_r, excess, s, t):
    """t_R = t_T, V_R > V_T, V_c = V_R - V_T, k = 1/2: a = -(1/2) V_c^2 / s."""
    v_t = v_r - excess
    v_target = velocity.target_speed(t, t, v_t)
    assert v_target == pytest.approx(v_t, rel=1e-12)
    a = velocity.acceleration_command(v_r, v_target, s, k=0.5, accel_max=math.inf,
                                      distance_floor=1e-9, speed_time_constant=0.0)
    assert a == pytest.approx(-0.5 * excess ** 2 / s, rel=1e-9)


def test_sign_follows_speed_error_and_limit_holds():
    fast = velocity.acceleration_command(250.0, 200.0, 1000.0, 2.0, 0.6, 1e-3, 0.0)
    slow = velocity.acceleration_command(150.0, 200.0, 1000.0, 2.0, 0.6, 1e-3, 0.0)
    assert fast == -0.6 and slow == 0.6
    assert velocity.acceleration_command(200.0, 200.0, 0.0, 2.0, 0.6, 1e-3, 20.0) == 0.0


def test_speed_floor_only_acts_far_out():
    # 100,000 ft out with 20 ft/s excess, Eq. (21) alone asks for ~0.008 ft/s^2 ...
    far = velocity.acceleration_command(210.0, 204.0, 30480.0, 2.0, 0.6, 1e-3, 0.0)
    floored = velocity.acceleration_command(210.0, 204.0, 30480.0, 2.0, 0.6, 1e-3, 20.0)
    assert abs(far) < 0.01 and floored == pytest.approx(-6.0 / 20.0)
    # ... close in the quadratic term is larger and unchanged by the floor.
    near = velocity.acceleration_command(206.0, 204.0, 20.0, 2.0, 0.6, 1e-3, 20.0)
    assert near == pytest.approx(-2.0 * 4.0 / 20.0)


def test_time_to_point_inflates_with_heading_change():
    straight = velocity.time_to_point(1000.0, 200.0, 0.3, 0.3)
    assert straight == pytest.approx(5.0)
    # heading change across +/-180 deg is wrapped: 179 deg to -179 deg is 2 deg
    across = velocity.time_to_point(1000.0, 200.0, math.radians(179), math.radians(-179))
    assert across == pytest.approx(5.0 * (1 + math.radians(2)))


def test_target_speed_limits():
    # stopping bound: sqrt(2 rho a R) around the tanker's airspeed
    v = velocity.limit_target_speed(1000.0, 204.0, 1000.0, 0.6, 0.1, 100.0, 300.0)
    assert v == pytest.approx(204.0 + math.sqrt(2 * 0.1 * 0.6 * 1000.0))
    # airspeed envelope
    assert velocity.limit_target_speed(1000.0, 204.0, 1e9, 0.6, 0.1, 182.88, 243.84) == 243.84
    assert velocity.limit_target_speed(0.0, 204.0, 1e9, 0.6, 0.1, 182.88, 243.84) == 182.88
    # at zero range the target is the tanker's airspeed
    assert velocity.limit_target_speed(500.0, 204.0, 0.0, 0.6, 0.1, 100.0, 300.0) == 204.0
