"""Plane geometry shared by the guidance equations.

Conventions of the note (Sec. II): a flat-earth plane with x = east and y = north;
heading psi is measured clockwise from north, the line-of-sight angle phi
counter-clockwise from east, both in [-pi, pi).  Everything here is SI-agnostic:
lengths and speeds only need to be consistent.
"""

from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi
_PI = math.pi
_MINUS_HALF_PI = -0.5 * math.pi


def wrap_angle(angle: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle + _PI) % TWO_PI - _PI


def sinc(x: float) -> float:
    """sin(x)/x, equal to 1 at 0 and accurate for tiny |x|."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return math.sin(x) / x


def heading_unit(heading: float) -> tuple[float, float]:
    """Unit vector (east, north) along a heading measured clockwise from north."""
    return math.sin(heading), math.cos(heading)


def propagate(east: float, north: float, course: float, speed: float,
              turn_rate: float, duration: float) -> tuple[float, float, float]:
    """Position and course after flying ``duration`` at constant speed and turn rate.

    The path is a circular arc; its chord has length speed*duration*sinc(turn/2) and
    points along the mean course, which is exact for any turn and reduces to the
    straight line at zero turn rate without a special case.

    Returns (east, north, course) at the end, the course wrapped to [-pi, pi).
    """
    turn = turn_rate * duration
    chord = speed * duration * sinc(0.5 * turn)
    mid = course + 0.5 * turn
    return (east + chord * math.sin(mid),
            north + chord * math.cos(mid),
            wrap_angle(course + turn))


def line_of_sight(east: float, north: float, target_east: float,
                  target_north: float) -> float:
    """Line-of-sight angle phi from the target to the aircraft, CCW from east."""
    return math.atan2(north - target_north, east - target_east)


def bearing_of_los(phi: float) -> float:
    """Heading (CW from north) of an aircraft flying straight down the line of sight
    phi towards the target: the relation of Eq. (5), psi = -pi/2 - phi."""
    return (_MINUS_HALF_PI - phi + _PI) % TWO_PI - _PI    # wrap_angle(-pi/2 - phi)
