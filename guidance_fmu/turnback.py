"""Turn-back and intercept: an addition to the note's law for the slow starts.

The note's law spends the longest times on the tanker's track at an airspeed limit.
A receiver that ends up *ahead* of the tanker can only wait: the law slows it to the
airspeed floor (600 ft/s) and the tanker (670 ft/s) closes at 70 ft/s, which from
20 nmi takes about half an hour.  A pilot would turn back, pass the tanker on the
reciprocal heading, and turn in behind it.  A receiver far *behind* can close at no
more than 800 - 670 = 130 ft/s, and every second its path does not point along the
tanker's is lost; there the law's rendezvous point lies far ahead and its PN arcs
slowly (0.1 deg/s) across, while the range opens.  This module adds, switchable
(parameter ``turnback``):

**Turn-back** (receiver ahead).  While the tanker flies straight, the receiver is
ahead of it inside a 90 deg cone, within :data:`ALIGNED_HEADING` of its heading and
the law flies straight (waiting), the predicted times of waiting and of turning back
are compared; the maneuver begins only if it is quicker by ``turnback_margin``:

1. ``TURN_OUT``: a full-rate turn (``turn_rate_max``) away from the tanker's track
   until the heading is within 90 deg of the tanker's reciprocal;
2. ``OUTBOUND``: a saturated heading hold on the reciprocal until the turn-in point;
3. ``TURN_IN``: a full-rate turn in the same sense, begun when the rest of the turn is
   predicted to end ``turnback_gap`` behind the tanker, until the heading is within
   90 deg of the tanker's;
4. ``ROLL_OUT``: the heading hold on the tanker's heading until within
   :data:`HANDBACK_HEADING` of it; then the note's law flies again, in trail.

The airspeed is held at the tanker's meanwhile (within the limits), so the receiver
ends in trail at the tanker's speed.  Two 180 deg turns in the same sense bring it
back to the lateral offset it started from; if the tanker is closer than the turns
take, the two join into one 360 deg orbit.

**Intercept** (receiver behind).  While the receiver is behind the tanker (along its
track), the receiver flies the straight collision course at the upper airspeed limit
onto the point ``turnback_gap`` behind the tanker (the time-optimal path at that speed,
bar the turns), as long as that intercept is predicted to take longer than
``turnback_intercept_time``; once it is predicted shorter than that by
``turnback_margin``, the approach follows.  The intercept may begin and go on while
the tanker turns: the course is recomputed every step against its current heading.

**Approach** (receiver in trail, after an intercept, or beyond ``turnback_far_range``
behind the tanker within 90 deg of its track and heading, with a straight tanker).  The
law steers; the airspeed stays at the upper limit until the speed excess over the
tanker must be shed at ``turnback_brake_fraction`` of ``accel_max``, along the profile
excess = sqrt(2 a_max (rho r_h + rho_b (R - r_h))) (R the range to the aim point,
rho the law's ``stopping_fraction``, rho_b the brake fraction, r_h =
``turnback_handback_range``).  At r_h the profile equals the law's own
stopping-distance bound sqrt(2 rho a_max R), and the law takes the speed back without a
jump.  The law alone sheds the excess at rho a_max = 0.2 ft/s^2 from about 42,000 ft
out (130 ft/s of excess); the approach sheds it at 1 ft/s^2 from about 9,000 ft.

**First turn** (a chase, beyond ``turnback_far_range``, tanker straight).  While the
law flies its Eq. (6) reorientation turn, the predicted time of a full-rate turn onto
the intercept course and that intercept (:func:`turn_then_intercept`) is compared for
the two senses; if the other sense is quicker by ``turnback_turn_margin``, the turn is
flown that way round until the heading is within :data:`HANDBACK_HEADING` of the
intercept course.  Only for a chase (:data:`CHASE_TIME`), and once a run.  Eq. (6)
turns toward the sign of Phi_f - phi, which sets up the note's final line of sight;
for a receiver 30-40 nmi out pointing away from the tanker that can be the long way
round, by up to 180 deg of turn at 800 ft/s, lost for good in the chase that follows.

Hysteresis: each maneuver is chosen once, with a margin in seconds, and then flown to
its end; the turn-back and the approach are abandoned when the tanker starts to turn
(their predictions assume a straight tanker), and the law takes over at once.  The
first-turn choice is made at most once a run.  The law runs all along (its engage
latch and gain follow the geometry flown); the addition only replaces its commands
while a maneuver flies (``GuidanceOutput.mode`` 3; in the approach only the
acceleration).

Predicted times (straight tanker, both aircraft in the same wind, so that relative
motion is that of the air-mass frame):

* wait: close the along-track distance D at V_T - V_min;
* turn back: a full loop 2 pi / omega, during which the receiver's own along-track
  displacement is zero and the tanker advances V_T 2 pi / omega, plus the reciprocal
  leg (D + gap - V_T 2 pi / omega) / (V_T + V_m) if that is positive, plus closing the
  gap (or the larger distance behind if the loop alone overshoots) at V_max - V_T;
* intercept: the collision course, |r + v_T t| = V_max t;
* first turn: a circular arc at the receiver's airspeed and ``turn_rate_max`` onto the
  collision course from the arc's end (the tanker advanced meanwhile), then that
  intercept.

Each closing is slowed near the end by the law's stopping-distance bound,
closure <= sqrt(2 rho a_max R), as the law's velocity controller is.  SI units;
standard library only.  Measured in ``docs/results.md`` (the envelope) and
``tools/ablation.py`` (variant 14).
"""

from __future__ import annotations

import math

from .geometry import heading_unit, wrap_angle

HALF_PI = 0.5 * math.pi
TWO_PI = 2.0 * math.pi
NMI = 1852.0            #: metres per nautical mile

#: Phases of the maneuver, reported in ``GuidanceOutput.mode`` as ``MODE_BASE + phase``.
IDLE, TURN_OUT, OUTBOUND, TURN_IN, ROLL_OUT, INTERCEPT, APPROACH, FIRST_TURN = range(8)
PHASE_NAMES = ("idle", "turn out", "outbound", "turn in", "roll out", "intercept",
               "approach", "first turn")

#: A turn-back is considered only while the receiver's heading is within this of the
#: tanker's (rad, 30 deg): it is then flying the tanker's track, waiting.
ALIGNED_HEADING = math.radians(30.0)
#: ... and only while the tanker flies straight: |turn rate| below this (rad/s,
#: 0.1 deg/s).  A tanker turn during the maneuver hands control back to the law.
STRAIGHT_TURN_RATE = math.radians(0.1)
#: The law takes over again once the heading is within this of the tanker's (rad).
HANDBACK_HEADING = math.radians(5.0)
#: The first-turn choice is only made for a chase: the intercept course is within 90 deg
#: of the tanker's heading and more than 90 deg from the receiver's, and the intercept
#: (from where the receiver is) is predicted to take longer than this (s).
CHASE_TIME = 400.0
#: Time constant of the saturated heading hold, s.
HEADING_TIME_CONSTANT = 10.0

#: The parameters, as (name, unit, default, minimum, maximum, minimum inclusive,
#: description); :data:`guidance_fmu.law.PARAMETERS` makes them guidance parameters.
PARAMETER_SPECS = (
    ("turnback", "1", 1.0, 0.0, 1.0, True,
     "turn-back addition: 1 = on (turn back instead of waiting ahead of the tanker, "
     "intercept when far behind it, approach in trail, first-turn choice), 0 = off (the "
     "note's law alone)"),
    ("turnback_margin", "s", 60.0, 0.0, 1e5, True,
     "hysteresis: a turn-back begins only if predicted quicker than waiting by this; an "
     "intercept ends this much below turnback_intercept_time"),
    ("turnback_gap", "m", 3000.0 * 0.3048, 0.0, 1e5, True,
     "distance behind the tanker both maneuvers aim at (3,000 ft)"),
    ("turnback_intercept_time", "s", 1200.0, 0.0, 1e6, True,
     "a receiver behind the tanker flies the straight intercept course at the upper "
     "airspeed limit while the intercept is predicted to take longer than this"),
    ("turnback_brake_fraction", "1", 0.5, 0.0, 1e6, True,
     "approach in trail: the speed excess over the tanker is shed at this fraction of "
     "accel_max, down to the law's own stopping-distance bound at "
     "turnback_handback_range (0, or not above stopping_fraction: no approach phase)"),
    ("turnback_turn_margin", "s", 20.0, 0.0, 1e5, True,
     "the law's reorientation turn is flown the other way round if a turn that way "
     "onto the intercept course is predicted quicker by this (0 disables)"),
    ("turnback_far_range", "m", 20.0 * NMI, 0.0, 1e7, True,
     "the first-turn choice and an approach in trail (not after an intercept) begin only "
     "beyond this range to the tanker aim point (20 nmi)"),
    ("turnback_handback_range", "m", 1000.0 * 0.3048, 0.0, 1e6, True,
     "the approach hands the speed back to the law at this range to the tanker aim "
     "point (1,000 ft)"),
)


def check_params(params) -> None:
    """The checks beyond the ranges: the switch is 0 or 1."""
    if params.turnback not in (0.0, 1.0):
        raise ValueError(f"guidance parameter turnback = {params.turnback!r} must be "
                         f"0 (off) or 1 (on)")


def closing_time(distance: float, closure_max: float, stop_k: float) -> float:
    """Time to close ``distance`` at ``closure_max``, slowed near the end by the
    stopping-distance bound closure <= sqrt(stop_k R), stop_k = 2 rho a_max."""
    if distance <= 0.0:
        return 0.0
    if closure_max <= 0.0:
        return math.inf
    if stop_k <= 0.0:
        return distance / closure_max
    r_star = closure_max * closure_max / stop_k     # where the bound equals closure_max
    if distance <= r_star:
        return 2.0 * math.sqrt(distance / stop_k)
    return (distance - r_star) / closure_max + 2.0 * r_star / closure_max


def intercept(rel_east: float, rel_north: float, tanker_heading: float,
              tanker_airspeed: float, speed: float) -> tuple[float, float]:
    """(time, heading) of the straight collision course at ``speed`` onto a point at
    ``rel_*`` from the receiver that moves at the tanker's air velocity (both aircraft
    in the same wind, so the air-mass frame).  Time inf if ``speed`` does not exceed
    the tanker's airspeed."""
    ue, un = heading_unit(tanker_heading)
    ve, vn = tanker_airspeed * ue, tanker_airspeed * un
    a = speed * speed - tanker_airspeed * tanker_airspeed
    if a <= 0.0:
        return math.inf, tanker_heading
    rv = rel_east * ve + rel_north * vn
    r2 = rel_east * rel_east + rel_north * rel_north
    t = (rv + math.sqrt(rv * rv + a * r2)) / a
    if t <= 0.0:
        return 0.0, tanker_heading
    return t, math.atan2(rel_east / t + ve, rel_north / t + vn)


def turn_then_intercept(rel_east: float, rel_north: float, heading: float, speed: float,
                        tanker_heading: float, tanker_airspeed: float, sense: int,
                        turn_rate: float, intercept_speed: float) -> float:
    """Predicted time of a full-rate turn in ``sense`` (+1 right) from ``heading`` onto
    the collision course (:func:`intercept`, at ``intercept_speed``) to a point at
    ``rel_*`` from the receiver moving with the tanker, plus that intercept.  The turn
    is a circular arc at ``speed``; its end heading is refined by iterating from the
    course of now (4 passes).  Time inf if the intercept cannot close."""
    ue, un = heading_unit(tanker_heading)
    _, psi = intercept(rel_east, rel_north, tanker_heading, tanker_airspeed,
                       intercept_speed)
    radius = speed / turn_rate
    total = math.inf
    for _ in range(4):
        angle = (sense * wrap_angle(psi - heading)) % TWO_PI
        t_turn = angle / turn_rate
        end = heading + sense * angle
        de = sense * radius * (math.cos(heading) - math.cos(end))
        dn = sense * radius * (math.sin(end) - math.sin(heading))
        move = tanker_airspeed * t_turn
        t_int, psi = intercept(rel_east + move * ue - de, rel_north + move * un - dn,
                               tanker_heading, tanker_airspeed, intercept_speed)
        total = t_turn + t_int
    return total


def predicted_times(ahead: float, tanker_airspeed: float, turn_rate_max: float,
                    airspeed_min: float, airspeed_max: float, stop_k: float,
                    gap: float) -> tuple[float, float]:
    """(wait, turn back): predicted times to close on the tanker for a receiver
    ``ahead`` (m, along the tanker's track) of it, flying its heading.  See the module
    docstring for the model."""
    v_t = tanker_airspeed
    wait = closing_time(ahead, v_t - airspeed_min, stop_k)
    v_m = min(max(v_t, airspeed_min), airspeed_max)
    t_loop = TWO_PI / turn_rate_max
    leg = ahead + gap - v_t * t_loop
    if leg >= 0.0:
        turn = t_loop + leg / (v_t + v_m) + closing_time(gap, airspeed_max - v_t, stop_k)
    else:
        turn = t_loop + closing_time(gap - leg, airspeed_max - v_t, stop_k)
    return wait, turn


class TurnBack:
    """The decisions and maneuvers; state: ``phase`` (one of :data:`PHASE_NAMES`) and
    ``sense`` (+1 = turning right, -1 = left, 1 for the intercept, 0 when idle)."""

    def __init__(self) -> None:
        self.reset()
        #: a first-turn choice has been flown (it is made once a run: the hysteresis)
        self.first_turned = False

    def reset(self) -> None:
        self.phase = IDLE
        self.sense = 0

    def get_state(self) -> dict:
        return {"turnback_phase": self.phase, "turnback_sense": self.sense,
                "turnback_first_turned": self.first_turned}

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state`'s keys from ``state``; a state without them (one
        saved before this addition existed) is idle.  Raises ValueError naming the
        values if they are not a turn-back state."""
        phase = state.get("turnback_phase", IDLE)
        sense = state.get("turnback_sense", 0)
        ok = (all(isinstance(v, int) and not isinstance(v, bool) for v in (phase, sense))
              and phase in range(len(PHASE_NAMES)) and sense in (-1, 0, 1)
              and (phase == IDLE) == (sense == 0))
        if not ok:
            raise ValueError(f"turnback_phase = {phase!r}, turnback_sense = {sense!r} is "
                             f"not a turn-back state (phase 1-7 with sense -1 or 1, or "
                             f"phase 0 with sense 0)")
        first = state.get("turnback_first_turned", False)
        if not isinstance(first, bool):
            raise ValueError(f"turnback_first_turned = {first!r} is not a boolean")
        self.phase, self.sense, self.first_turned = phase, sense, first

    def snapshot(self) -> tuple:
        """The state as an opaque value for :meth:`restore`: what :meth:`get_state`
        holds, without building a dict (taken before every guidance step, to undo it)."""
        return (self.phase, self.sense, self.first_turned)

    def restore(self, snapshot: tuple) -> None:
        """Back to a :meth:`snapshot` of this object, exactly (no checks: it is ours)."""
        self.phase, self.sense, self.first_turned = snapshot

    def step(self, p, receiver, tanker, aim_east: float, aim_north: float,
             heading_rate_cmd: float, acceleration_cmd: float,
             reorienting: bool = False) -> tuple[float, float]:
        """The commands for this instant, (heading rate, acceleration): the law's
        (``heading_rate_cmd``, ``acceleration_cmd``) unless a maneuver flies.  ``p`` is the
        GuidanceParams, ``aim_*`` the tanker aim point (the tanker moved
        ``standoff_behind`` back).  Advances :attr:`phase`."""
        psi_t = tanker.heading
        rel_heading = wrap_angle(receiver.heading - psi_t)
        straight = abs(tanker.turn_rate) < STRAIGHT_TURN_RATE
        ue, un = heading_unit(psi_t)
        de = receiver.east - aim_east
        dn = receiver.north - aim_north
        ahead = de * ue + dn * un          # receiver ahead of the aim point, along track
        omega = p.turn_rate_max

        far = de * de + dn * dn > p.turnback_far_range * p.turnback_far_range
        if (self.phase == IDLE and reorienting and straight and p.turnback_turn_margin > 0.0
                and heading_rate_cmd != 0.0 and far and not self.first_turned):
            gap_e, gap_n = -de - p.turnback_gap * ue, -dn - p.turnback_gap * un
            t_int, psi_int = intercept(gap_e, gap_n, psi_t, tanker.airspeed, p.airspeed_max)
            if (t_int > CHASE_TIME and abs(wrap_angle(psi_int - psi_t)) < HALF_PI
                    and abs(wrap_angle(psi_int - receiver.heading)) > HALF_PI):   # a chase
                law_sense = 1 if heading_rate_cmd > 0.0 else -1
                t_law, t_other = (turn_then_intercept(gap_e, gap_n, receiver.heading,
                                                      receiver.airspeed, psi_t,
                                                      tanker.airspeed, s, omega,
                                                      p.airspeed_max)
                                  for s in (law_sense, -law_sense))
                if t_other + p.turnback_turn_margin < t_law:
                    self.phase, self.sense = FIRST_TURN, -law_sense
                    self.first_turned = True
        if self.phase == FIRST_TURN:
            _, psi_int = intercept(-de - p.turnback_gap * ue, -dn - p.turnback_gap * un,
                                   psi_t, tanker.airspeed, p.airspeed_max)
            if abs(wrap_angle(psi_int - receiver.heading)) > HANDBACK_HEADING:
                return self.sense * omega, acceleration_cmd
            self.reset()                 # on the intercept course: as from idle below

        if self.phase in (IDLE, INTERCEPT) and ahead < 0.0:
            t_int, psi_int = intercept(-de - p.turnback_gap * ue, -dn - p.turnback_gap * un,
                                       psi_t, tanker.airspeed, p.airspeed_max)
            if self.phase == IDLE and t_int > p.turnback_intercept_time:
                self.phase, self.sense = INTERCEPT, 1
            elif self.phase == INTERCEPT and t_int < p.turnback_intercept_time - p.turnback_margin:
                self.phase = APPROACH
            if self.phase == INTERCEPT:
                err = wrap_angle(psi_int - receiver.heading)
                cmd = min(max(err / HEADING_TIME_CONSTANT, -omega), omega)
                return cmd, self._hold_speed(p, receiver, p.airspeed_max)
        if (self.phase == IDLE and far and straight and ahead < -abs(de * un - dn * ue)
                and abs(rel_heading) < ALIGNED_HEADING and self._braking(p, de, dn)):
            self.phase, self.sense = APPROACH, 1          # a chase in trail
        if self.phase == APPROACH:
            # the law steers; the speed follows the braking profile down to the law's
            # own stopping-distance bound at turnback_handback_range
            if ahead < 0.0 and straight and self._braking(p, de, dn):
                rho_b = p.turnback_brake_fraction
                r_h = p.turnback_handback_range
                excess = math.sqrt(2.0 * p.accel_max * (p.stopping_fraction * r_h
                                   + rho_b * (math.hypot(de, dn) - r_h)))
                v_t = tanker.airspeed
                if v_t + excess < p.airspeed_max:
                    target = max(v_t + excess, p.airspeed_min)
                    feed = -rho_b * p.accel_max
                else:
                    target, feed = p.airspeed_max, 0.0
                return heading_rate_cmd, self._hold_speed(p, receiver, target, feed)
            self.reset()
            return heading_rate_cmd, acceleration_cmd
        if self.phase == INTERCEPT:                       # no longer behind
            self.reset()
            return heading_rate_cmd, acceleration_cmd
        if self.phase == IDLE:
            lateral = de * un - dn * ue    # + = right of the tanker's track
            settled = abs(heading_rate_cmd) < STRAIGHT_TURN_RATE
            if not (straight and settled and ahead > abs(lateral)
                    and abs(rel_heading) < ALIGNED_HEADING):
                return heading_rate_cmd, acceleration_cmd
            wait, turn = predicted_times(ahead, tanker.airspeed, omega, p.airspeed_min,
                                         p.airspeed_max,
                                         2.0 * p.stopping_fraction * p.accel_max,
                                         p.turnback_gap)
            if not turn + p.turnback_margin < wait:
                return heading_rate_cmd, acceleration_cmd
            self.phase = TURN_OUT
            self.sense = 1 if lateral >= 0.0 else -1      # turn away from the track
        elif not straight:
            self.reset()                                   # prediction void: hand back
            return heading_rate_cmd, acceleration_cmd

        if self.phase == TURN_OUT and abs(wrap_angle(rel_heading - math.pi)) <= HALF_PI:
            self.phase = OUTBOUND
        if self.phase == OUTBOUND:
            # remaining turn from here to the tanker's heading, in the turn's sense
            to_go = (-self.sense * rel_heading) % TWO_PI
            own = -receiver.airspeed * math.sin(rel_heading) / (self.sense * omega)
            if ahead + own - tanker.airspeed * to_go / omega <= -p.turnback_gap:
                self.phase = TURN_IN
        if self.phase == TURN_IN and abs(rel_heading) <= HALF_PI:
            self.phase = ROLL_OUT
        if self.phase == ROLL_OUT and abs(rel_heading) < HANDBACK_HEADING:
            self.reset()
            return heading_rate_cmd, acceleration_cmd

        if self.phase in (TURN_OUT, TURN_IN):
            cmd = self.sense * omega
        else:
            target = psi_t + math.pi if self.phase == OUTBOUND else psi_t
            err = wrap_angle(target - receiver.heading)
            cmd = min(max(err / HEADING_TIME_CONSTANT, -omega), omega)
        v_m = min(max(tanker.airspeed, p.airspeed_min), p.airspeed_max)
        return cmd, self._hold_speed(p, receiver, v_m)

    @staticmethod
    def _braking(p, de: float, dn: float) -> bool:
        """True while the approach may fly: beyond turnback_handback_range from the aim
        point ((de, dn) is the receiver from it), with a braking fraction above the
        law's stopping_fraction (so its profile allows more speed excess than the
        law's stopping-distance bound)."""
        return (p.turnback_brake_fraction > p.stopping_fraction
                and de * de + dn * dn > p.turnback_handback_range ** 2)

    @staticmethod
    def _hold_speed(p, receiver, speed: float, feed: float = 0.0) -> float:
        """Acceleration toward ``speed``: ``feed`` (the target's own rate) plus
        |dV| / speed_time_constant, within a_max."""
        dv = speed - receiver.airspeed
        tau = p.speed_time_constant
        accel = feed + (dv / tau if tau > 0.0 else math.copysign(p.accel_max, dv))
        return min(max(accel, -p.accel_max), p.accel_max)
