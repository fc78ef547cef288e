"""Proportional navigation with an adaptive gain: Eqs. (1), (2), (4), (6), (8).

Every function takes the PN target (the point PN steers at) explicitly; which point
that is, the rendezvous point or a look-ahead point, is decided in :mod:`.law`.
"""

from __future__ import annotations

import math

from .fastpath import clamp
from .geometry import bearing_of_los, heading_unit, wrap_angle

_TINY = 1e-12


def los_rate(rel_east: float, rel_north: float, v_east: float, v_north: float) -> float:
    """Eq. (2): rate of the line-of-sight angle for a frozen target.

    ``rel_*`` is receiver minus target position, ``v_*`` the receiver's ground
    velocity.  Zero at zero range, where the angle is undefined.
    """
    s2 = rel_east * rel_east + rel_north * rel_north
    if s2 < _TINY:
        return 0.0
    return (v_north * rel_east - v_east * rel_north) / s2


def pn_command(gain: float, phi_dot: float) -> float:
    """Eq. (1): heading-rate command -lambda * dphi/dt (unlimited)."""
    return -gain * phi_dot


def heading_offset(heading: float, phi: float) -> float:
    """Angle from the bearing to the target to the receiver heading, in [-pi, pi)."""
    return wrap_angle(heading - bearing_of_los(phi))


def required_gain(heading: float, phi: float, phi_final: float) -> float:
    """Eq. (4) evaluated at the current state: the gain lambda that, flown at constant
    gain with perfect tracking, ends on the final heading constraint.

    dphi = Phi_f - phi is wrapped; the heading change dpsi is *not* wrapped on its own
    but taken as the one the line-of-sight sweep implies, dpsi = -(dphi + e) with e the
    current heading offset from the line of sight.  This equals Psi_f - psi modulo 2 pi
    (Psi_f = -pi/2 - Phi_f, Eq. 5), so lambda = -dpsi/dphi = 1 + e/dphi.  Returns
    +/-inf when dphi = 0.
    """
    dphi = wrap_angle(phi_final - phi)
    e = heading_offset(heading, phi)
    if dphi == 0.0:
        return math.inf if e >= 0.0 else -math.inf
    return 1.0 + e / dphi


def reorientation_command(turn_rate_max: float, phi: float, phi_final: float) -> float:
    """Eq. (6): full-rate turn toward sgn(Phi_f - phi) (wrapped), which raises the
    required gain of Eq. (4) until PN can engage."""
    return turn_rate_max if wrap_angle(phi_final - phi) >= 0.0 else -turn_rate_max


def adapt_gain(gain: float, gain_required: float, kappa: float, range_rate: float,
               s: float, dt: float, gain_min: float, gain_max: float) -> float:
    """Eq. (8) advanced over dt.

    Printed: dlambda/dt = (kappa/s)(lambda - lambda_req) ds/dt, the bracket of Eq. (8)
    written with lambda_req = -dpsi/dphi.  While closing (ds/dt < 0) that pulls lambda
    toward lambda_req; while opening it pushes lambda away, to the lower clamp, where
    PN barely turns and a receiver that has passed the tanker head-on keeps flying
    away.  Here the rate is kappa |ds/dt| / s in both cases: lambda always relaxes
    toward lambda_req, with the note's time scale.  With lambda_req held over the
    step this is linear in lambda and is integrated exactly (an exponential), because
    explicit Euler overshoots once kappa |ds/dt| dt / s > 1.  The target gain and the
    result are clamped to [gain_min, gain_max].
    """
    target = clamp(gain_required, gain_min, gain_max)
    if s < _TINY:
        return clamp(gain, gain_min, gain_max)
    exponent = -kappa * abs(range_rate) / s * dt
    new = target + (gain - target) * math.exp(exponent)
    return clamp(new, gain_min, gain_max)


def should_disengage(gain_required: float, heading: float, phi: float) -> bool:
    """True when latched PN can no longer bring the receiver to its target: the target
    is behind the receiver (heading offset from the line of sight beyond 90 deg) and
    Eq. (4) has no solution with lambda > 1 (the heading must sweep against the line
    of sight).  The receiver then flies the Eq. (6) reorientation turn again until
    Eq. (4) exceeds 2, the note's engage rule; the gap between 1 and 2 keeps PN from
    flapping on and off."""
    return gain_required < 1.0 and abs(heading_offset(heading, phi)) > 0.5 * math.pi


def lookahead_point(rec_east: float, rec_north: float, pt_east: float, pt_north: float,
                    course: float, distance: float) -> tuple[float, float]:
    """Point on the line through (pt_east, pt_north) along ``course`` that lies
    ``distance`` from the receiver, ahead of the given point.

    Used once the rendezvous point is closer than ``distance``: PN then steers at a
    point slid forward along the predicted tanker path, which keeps its loop gain
    lambda V / s bounded (path following in the manner of L1 guidance).
    """
    ue, un = heading_unit(course)
    we = rec_east - pt_east
    wn = rec_north - pt_north
    wu = we * ue + wn * un
    disc = wu * wu - (we * we + wn * wn) + distance * distance
    disc = 0.0 if 0.0 > disc else disc          # max(disc, 0.0)
    d = wu + math.sqrt(disc)
    d = d if d > 0.0 else 0.0                   # max(0.0, d)
    return pt_east + d * ue, pt_north + d * un
