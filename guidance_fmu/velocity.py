"""The coupled velocity controller, Eqs. (15)-(21)."""

from __future__ import annotations

import math

from .fastpath import clamp
from .geometry import wrap_angle


def time_to_point(distance: float, groundspeed: float, heading: float,
                  heading_at_point: float) -> float:
    """Eqs. (15)/(18): distance over groundspeed, inflated by the heading change
    still to be flown, (R / V)(1 + |dpsi|) with dpsi of Eqs. (16)/(19) wrapped."""
    return distance / groundspeed * (1.0 + abs(wrap_angle(heading - heading_at_point)))


def target_speed(t_receiver: float, t_tanker: float, tanker_airspeed: float) -> float:
    """The target velocity inside Eq. (21): sqrt((t_R + 1)/(t_T + 1)) V_T.

    V_T is the tanker's *airspeed*: the rendezvous condition Eq. (12) is on airspeed.
    """
    return math.sqrt((t_receiver + 1.0) / (t_tanker + 1.0)) * tanker_airspeed


def limit_target_speed(v_target: float, tanker_airspeed: float, range_tr: float,
                       accel_max: float, stopping_fraction: float,
                       airspeed_min: float, airspeed_max: float) -> float:
    """The limits Eq. (21)'s target velocity is "subject to".

    1. Stopping distance: |V_target - V_T| <= sqrt(2 rho a_max R_TR), so that the speed
       excess can be shed at a_max within the fraction rho of the range to the tanker.
    2. The receiver's airspeed envelope [airspeed_min, airspeed_max].
    """
    bound = math.sqrt(2.0 * stopping_fraction * accel_max * range_tr)
    v = clamp(v_target, tanker_airspeed - bound, tanker_airspeed + bound)
    return clamp(v, airspeed_min, airspeed_max)


def acceleration_command(airspeed: float, v_target: float, distance: float, k: float,
                         accel_max: float, distance_floor: float,
                         speed_time_constant: float) -> float:
    """Eq. (21): a = -k (V_R - V_target)^2 / R_RRZ sgn(V_R - V_target), limited to
    +/- accel_max.

    ``distance_floor`` only guards the division at zero range.  Because Eq. (21)
    scales as 1/R_RRZ, a receiver far from the rendezvous point barely follows its
    target speed (0.02-0.2 ft/s^2 at 100,000 ft); the magnitude is therefore never
    below |V_R - V_target| / speed_time_constant (0 disables this floor).  Close in,
    where the quadratic term is the larger, Eq. (21) is unchanged.
    """
    dv = airspeed - v_target
    distance = distance_floor if distance_floor > distance else distance  # max(distance, floor)
    magnitude = k * dv * dv / distance
    if speed_time_constant > 0.0:
        floor = abs(dv) / speed_time_constant
        magnitude = floor if floor > magnitude else magnitude       # max(magnitude, floor)
    a = -magnitude if dv > 0.0 else magnitude
    return clamp(a, -accel_max, accel_max)
