"""Rendezvous-point estimator, Eqs. (9)-(11) with the constraints of Eqs. (3) and (5).

The receiver knows only the tanker's current state.  The time to rendezvous t_hat is
estimated from range, heading difference and the *signed* along-track distance; the
tanker is then propagated over t_hat at its current groundspeed and turn rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .geometry import bearing_of_los, heading_unit, propagate, wrap_angle
from .fastpath import fast_init

HALF_PI = 0.5 * math.pi


@fast_init
@dataclass(frozen=True)
class RendezvousEstimate:
    """Predicted rendezvous point and the final constraints there."""

    t_hat: float          #: estimated time to rendezvous, s (Eq. 9), >= 0
    east: float           #: rendezvous point east (x_RZ)
    north: float          #: rendezvous point north (y_RZ)
    course: float         #: tanker ground course at the rendezvous point, rad
    heading: float        #: final heading constraint Psi_f = psi_RZ, rad (Eq. 3)
    los: float            #: final line-of-sight constraint Phi_f, rad (Eq. 5)
    range_tr: float       #: receiver-to-tanker range R_TR (Eq. 10)
    along_track: float    #: signed along-track distance dy_RFE, + when the tanker is ahead
    heading_diff: float   #: Delta psi = psi_R - psi_T wrapped, rad (Eq. 11)


def cubic_factor(heading_diff: float) -> float:
    """The factor -(|dpsi| - pi/2)^3 / (pi/2)^3 of Eq. (9).

    Printed with a signed dpsi it reaches 8 at dpsi = -pi/2 and makes t_hat negative;
    with |dpsi| it runs from +1 (same heading) through 0 (crossing at right angles) to
    -1 (opposite headings) and is left/right symmetric.
    """
    x = (abs(heading_diff) - HALF_PI) / HALF_PI
    return -(x * x * x)


def time_to_rendezvous(range_tr: float, along_track: float, heading_diff: float,
                       groundspeed: float) -> float:
    """Eq. (9) with a signed along-track distance and |dpsi| in the cubic, kept >= 0.

    ``along_track`` is positive when the tanker is ahead of the receiver, measured
    along the tanker's heading.  Directly behind on the tanker's heading it equals the
    range and t_hat = 0; directly ahead it is minus the range and t_hat = 2 R / V.
    """
    ad = abs(heading_diff)
    t_hat = (range_tr * (1.0 + ad) - along_track * cubic_factor(heading_diff)) / groundspeed
    return t_hat if t_hat > 0.0 else 0.0    # max(0.0, t_hat)


def estimate_rendezvous(rec_east: float, rec_north: float, rec_heading: float,
                        rec_groundspeed: float,
                        tgt_east: float, tgt_north: float, tgt_heading: float,
                        tgt_course: float, tgt_groundspeed: float,
                        tgt_turn_rate: float,
                        time_to_go=None) -> RendezvousEstimate:
    """Predict the rendezvous point of a receiver with a (possibly turning) target.

    The target (the tanker, or its stand-off aim point) is propagated over t_hat along
    a circular arc at its current groundspeed and turn rate, starting on its ground
    course; its heading at the rendezvous point is psi_T + r t_hat (Eq. 3) and the
    final line of sight follows from Eq. (5).

    ``time_to_go`` replaces :func:`time_to_rendezvous` (Eq. 9) when given, with the
    same arguments (the law passes its own, see ``RendezvousGuidance``).
    """
    return RendezvousEstimate(*rendezvous_point(
        rec_east, rec_north, rec_heading, rec_groundspeed, tgt_east, tgt_north,
        tgt_heading, tgt_course, tgt_groundspeed, tgt_turn_rate, time_to_go))


def rendezvous_point(rec_east: float, rec_north: float, rec_heading: float,
                     rec_groundspeed: float,
                     tgt_east: float, tgt_north: float, tgt_heading: float,
                     tgt_course: float, tgt_groundspeed: float,
                     tgt_turn_rate: float, time_to_go=None) -> tuple:
    """:func:`estimate_rendezvous` as a plain tuple in the fields' order of
    :class:`RendezvousEstimate`: the law's per-step form, which unpacks it into
    names (a record of nine fields costs more than the rest of this function)."""
    de = tgt_east - rec_east
    dn = tgt_north - rec_north
    range_tr = math.hypot(de, dn)                              # Eq. (10)
    ue, un = heading_unit(tgt_heading)
    along_track = de * ue + dn * un                           # signed dy_RFE
    heading_diff = wrap_angle(rec_heading - tgt_heading)      # Eq. (11)
    t_hat = (time_to_go or time_to_rendezvous)(range_tr, along_track, heading_diff,
                                                rec_groundspeed)
    rz_east, rz_north, rz_course = propagate(tgt_east, tgt_north, tgt_course,
                                             tgt_groundspeed, tgt_turn_rate, t_hat)
    psi_f = wrap_angle(tgt_heading + tgt_turn_rate * t_hat)   # Eq. (3)
    phi_f = bearing_of_los(psi_f)                              # Eq. (5): -pi/2 - Psi_f
    return (t_hat, rz_east, rz_north, rz_course, psi_f, phi_f, range_tr, along_track,
            heading_diff)
