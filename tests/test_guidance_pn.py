"""Proportional navigation, Eqs. (1), (2), (4), (6), (8)."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from guidance_fmu import geometry, pn


def fly_pure_pn(east, north, heading, gain, speed=200.0):
    """Fly psi_dot = -gain * phi_dot at a frozen target at the origin (RK4)."""
    def deriv(state):
        e, n, psi = state
        ve, vn = speed * math.sin(psi), speed * math.cos(psi)
        return ve, vn, -gain * pn.los_rate(e, n, ve, vn)

    state = (east, north, heading)
    s0 = math.hypot(east, north)
    for _ in range(100_000):
        s = math.hypot(state[0], state[1])
        if s < 1e-4 * s0:
            return state
        dt = min(0.002 * s, 0.002 * s0) / speed
        k1 = deriv(state)
        k2 = deriv(tuple(x + 0.5 * dt * k for x, k in zip(state, k1)))
        k3 = deriv(tuple(x + 0.5 * dt * k for x, k in zip(state, k2)))
        k4 = deriv(tuple(x + dt * k for x, k in zip(state, k3)))
        new = tuple(x + dt / 6 * (a + 2 * b + 2 * c + d)
                    for x, a, b, c, d in zip(state, k1, k2, k3, k4))
        state = new
    raise AssertionError("PN did not reach the target")


@settings(max_examples=40, deadline=None)
@given(phi0=st.floats(-math.pi, math.pi), gain=st.floats(2.2, 12.0),
       fraction=st.floats(0.05, 0.95), side=st.sampled_from([-1.0, 1.0]),
       distance=st.floats(1e3, 1e5))
def test_pn_at_eq4_gain_arrives_on_the_constrained_heading(phi0, gain, fraction, side,
                                                           distance):
    # An engaging geometry: the LOS still has to sweep dphi, the heading offset is e.
    dphi = side * fraction * math.pi / (gain - 1.0)
    e = dphi * (gain - 1.0)
    heading0 = geometry.wrap_angle(geometry.bearing_of_los(phi0) + e)
    phi_final = geometry.wrap_angle(phi0 + dphi)
    psi_final = geometry.bearing_of_los(phi_final)           # Eq. (5)
    required = pn.required_gain(heading0, phi0, phi_final)   # Eq. (4)
    assert required == pytest.approx(gain, rel=1e-6)
    east, north = distance * math.cos(phi0), distance * math.sin(phi0)
    _, _, heading = fly_pure_pn(east, north, heading0, required)
    assert abs(math.degrees(geometry.wrap_angle(heading - psi_final))) < 0.5


def test_los_rate_matches_eq2_and_vanishes_at_zero_range():
    # receiver east of the target flying north: phi grows at V/s
    assert pn.los_rate(1000.0, 0.0, 0.0, 200.0) == pytest.approx(0.2)
    assert pn.los_rate(0.0, 0.0, 0.0, 200.0) == 0.0


def test_required_gain_is_consistent_across_180_deg():
    # heading offset e = +10 deg, LOS sweep +5 deg -> lambda = 3, whatever the wrap
    for phi in (math.radians(179.0), math.radians(-179.0), 0.0):
        heading = geometry.wrap_angle(geometry.bearing_of_los(phi) + math.radians(10.0))
        phi_f = geometry.wrap_angle(phi + math.radians(5.0))
        assert pn.required_gain(heading, phi, phi_f) == pytest.approx(3.0)


def test_reorientation_turn_raises_the_gain_until_it_engages():
    phi = 0.3
    phi_f = 1.0
    heading = geometry.bearing_of_los(phi) - 1.0   # e = -1 rad, sweep +0.7: no PN
    assert pn.required_gain(heading, phi, phi_f) < 2.0
    rate = pn.reorientation_command(math.radians(2.0), phi, phi_f)
    gains = []
    for _ in range(2000):
        heading += rate * 0.1
        gains.append(pn.required_gain(heading, phi, phi_f))
        if gains[-1] > 2.0:
            break
    assert gains[-1] > 2.0


def test_adapt_gain_pulls_toward_required_gain_while_closing():
    g = pn.adapt_gain(10.0, 4.0, kappa=1.0, range_rate=-200.0, s=2000.0, dt=1.0,
                      gain_min=2.0, gain_max=50.0)
    assert g == pytest.approx(4.0 + 6.0 * math.exp(-0.1))
    # exact integration never overshoots, even for huge kappa*|sdot|*dt/s
    g = pn.adapt_gain(10.0, 4.0, kappa=1.0, range_rate=-200.0, s=1.0, dt=1.0,
                      gain_min=2.0, gain_max=50.0)
    assert g == pytest.approx(4.0)
    # clamped target and result
    assert pn.adapt_gain(10.0, -math.inf, 1.0, -200.0, 100.0, 10.0, 2.0, 50.0) == pytest.approx(2.0)
    assert pn.adapt_gain(10.0, math.inf, 1.0, -200.0, 100.0, 10.0, 2.0, 50.0) == pytest.approx(50.0)


def test_lookahead_point_is_at_the_distance_ahead_on_the_path():
    e, n = pn.lookahead_point(-100.0, -300.0, 0.0, 0.0, 0.0, 1000.0)
    assert math.hypot(e + 100.0, n + 300.0) == pytest.approx(1000.0)
    assert e == pytest.approx(0.0) and n > 0.0


def test_disengage_only_when_the_target_is_behind_and_no_gain_above_1_works():
    phi = 0.0
    behind = geometry.wrap_angle(geometry.bearing_of_los(phi) + math.radians(150.0))
    ahead = geometry.wrap_angle(geometry.bearing_of_los(phi) + math.radians(30.0))
    assert pn.should_disengage(0.5, behind, phi)
    assert not pn.should_disengage(1.5, behind, phi)    # hysteresis band [1, 2]
    assert not pn.should_disengage(-5.0, ahead, phi)
