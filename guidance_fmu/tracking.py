"""Bringing a late, noisy state forward to now: prediction and a complementary filter.

The guidance law (:mod:`guidance_fmu.law`) wants the tanker's and its own state *now*.
Over a datalink it gets the tanker's state as it was at the message's time of
validity, with noise; from a navigation system it gets its own, with noise.  This
module turns such messages into an estimate at the current time.  SI units, standard
library only.

Prediction (:func:`propagate`)
------------------------------
The aircraft flies on at its airspeed and turn rate, in the wind its message implies
(wind = ground velocity - airspeed * nose direction, held constant): the heading
advances by r dt, the air velocity turns with it, the position moves along the arc
plus the wind drift.  Exact for a constant turn in a uniform wind.  The tanker's
message carries its turn rate; a change of it (the start or end of a turn) is only
known when the next message says so.

Filter (:class:`StateTracker`)
------------------------------
A complementary (alpha) filter per component, aided by the prediction: between
messages the estimate is predicted forward; when a new message arrives (a time of
validity later than the last one's) it is predicted to now, z, and the estimate x
moves toward it, x += alpha (z - x), with alpha = 1 - exp(-dt / tau): dt is the time
between the two messages' times of validity and tau the component's time constant
(0: take the message as it is).  Position, ground velocity, heading and airspeed each
have their own tau; the turn rate is taken from the message.  As the prediction uses
the estimate's own velocity and turn rate, a steady flight, straight or turning,
leaves no lag; what is filtered is the noise.  On white noise of 1-sigma s per
message the estimate keeps s * sqrt(alpha / (2 - alpha)): with 10 messages a second
and tau = 10 s, a 3 ft position noise leaves 0.21 ft.  After an outage dt is long and
alpha near 1: the first new message resets the estimate.

The wind along the tanker's path is not constant (the shipped wind stand-in changes
by 80 ft/s over 50,000 ft of east position: 1.07 ft/s per second for a tanker flying
east at 670 ft/s).  Held constant over a message's latency, it leaves the estimated
ground velocity stale by the wind change over the latency (0.21 ft/s, 0.018 deg of
course, at 0.2 s), and the position filter integrates that.  So the tracker also
estimates the wind's rate of change: the velocity change between two messages that
the constant-wind prediction misses, divided by the time between them, smoothed with
its own time constant (``wind_rate``; 0: not estimated), and used in every prediction
(the wind then changes linearly).  The defaults (:data:`guidance_fmu.link.TRACKING_PARAMETERS`)
were chosen on the Fig. 2 and Table 2 starts, see docs/datalink.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .law import AircraftState

_SMALL_TURN = 1e-12   # |r dt| below which the arc is flown as a straight line


def _wrap(angle: float) -> float:
    if -math.pi <= angle < math.pi:
        return angle
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def propagate(s: AircraftState, dt: float, wind_rate=(0.0, 0.0)) -> AircraftState:
    """``s`` flown on for ``dt`` seconds at constant airspeed and turn rate in the wind
    it implies, changing at ``wind_rate`` (north, east; m/s2) (see the module
    docstring).  ``dt = 0`` returns ``s`` itself."""
    if dt == 0.0:
        return s
    se, ce = math.sin(s.heading), math.cos(s.heading)
    wind_e = s.v_east - s.airspeed * se
    wind_n = s.v_north - s.airspeed * ce
    if wind_rate[0] != 0.0 or wind_rate[1] != 0.0:
        # the drift of a wind changing linearly: the mean wind over dt, and the end wind
        mid_n, mid_e = wind_n + 0.5 * wind_rate[0] * dt, wind_e + 0.5 * wind_rate[1] * dt
        end_n, end_e = wind_n + wind_rate[0] * dt, wind_e + wind_rate[1] * dt
    else:
        mid_n, mid_e = end_n, end_e = wind_n, wind_e
    turn = s.turn_rate * dt
    psi = s.heading + turn
    if abs(turn) < _SMALL_TURN:
        chord = s.airspeed * dt
    else:
        chord = s.airspeed * dt * math.sin(0.5 * turn) / (0.5 * turn)
    mid = s.heading + 0.5 * turn
    s1, c1 = math.sin(psi), math.cos(psi)
    return AircraftState(north=s.north + mid_n * dt + chord * math.cos(mid),
                         east=s.east + mid_e * dt + chord * math.sin(mid),
                         v_north=end_n + s.airspeed * c1,
                         v_east=end_e + s.airspeed * s1,
                         heading=_wrap(psi), airspeed=s.airspeed, turn_rate=s.turn_rate)


@dataclass(frozen=True)
class FilterTimes:
    """Time constants of a :class:`StateTracker`, s (0: no smoothing; for
    ``wind_rate``, 0: the wind is held constant, its rate is not estimated)."""

    position: float = 0.0
    velocity: float = 0.0
    heading: float = 0.0
    airspeed: float = 0.0
    wind_rate: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"filter time constant {f.name} = {v!r} s must be a "
                                 f"finite number >= 0")


def _alpha(dt: float, tau: float) -> float:
    return 1.0 if tau <= 0.0 else -math.expm1(-dt / tau)


class StateTracker:
    """The estimate of one aircraft's state now, from messages with times of validity.

    :meth:`update` once per guidance step with the newest message, its time of
    validity and the current time; it returns the estimate at the current time."""

    def __init__(self, times: FilterTimes | None = None) -> None:
        self.times = times if times is not None else FilterTimes()
        self.reset()

    def reset(self) -> None:
        self.estimate: AircraftState | None = None
        self.time = 0.0              #: time of the estimate
        self.last_validity = 0.0     #: time of validity of the last message used
        self.last_message: AircraftState | None = None   #: that message, as received
        self.wind_rate = (0.0, 0.0)  #: estimated rate of change of the wind, m/s2

    def update(self, message: AircraftState, validity: float, t: float) -> AircraftState:
        """The estimate at ``t`` after ``message`` (true at ``validity`` <= ``t``)."""
        if self.estimate is None:
            self.estimate = propagate(message, t - validity)
            self.time = t
            self.last_validity = validity
            self.last_message = message
            return self.estimate
        x = propagate(self.estimate, t - self.time, self.wind_rate)
        if validity > self.last_validity:
            dt = validity - self.last_validity
            k = self.times
            if k.wind_rate > 0.0:
                # the velocity change the constant-wind prediction misses, per second
                p = propagate(self.last_message, dt)
                aw = _alpha(dt, k.wind_rate)
                wn, we = self.wind_rate
                self.wind_rate = (wn + aw * ((message.v_north - p.v_north) / dt - wn),
                                  we + aw * ((message.v_east - p.v_east) / dt - we))
            z = propagate(message, t - validity, self.wind_rate)
            ap, av = _alpha(dt, k.position), _alpha(dt, k.velocity)
            ah, aa = _alpha(dt, k.heading), _alpha(dt, k.airspeed)
            x = AircraftState(
                north=x.north + ap * (z.north - x.north),
                east=x.east + ap * (z.east - x.east),
                v_north=x.v_north + av * (z.v_north - x.v_north),
                v_east=x.v_east + av * (z.v_east - x.v_east),
                heading=_wrap(x.heading + ah * _wrap(z.heading - x.heading)),
                airspeed=x.airspeed + aa * (z.airspeed - x.airspeed),
                turn_rate=z.turn_rate)
            self.last_validity = validity
            self.last_message = message
        self.estimate = x
        self.time = t
        return x

    def get_state(self) -> dict:
        def plain(s):
            return None if s is None else [getattr(s, f.name) for f in fields(AircraftState)]
        return {"estimate": plain(self.estimate), "time": self.time,
                "last_validity": self.last_validity, "last_message": plain(self.last_message),
                "wind_rate": list(self.wind_rate)}

    def set_state(self, state: dict) -> None:
        """Restore a dict from :meth:`get_state`; ValueError (nothing changed) if it is
        not one."""
        keys = {"estimate", "time", "last_validity", "last_message", "wind_rate"}
        if not isinstance(state, dict) or set(state) != keys:
            raise ValueError(f"not a state tracker state: {state!r}")

        def numbers(v, n):
            return (isinstance(v, list) and len(v) == n
                    and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                            and math.isfinite(x) for x in v))

        n = len(fields(AircraftState))
        est, msg = state["estimate"], state["last_message"]
        if not (numbers([state["time"], state["last_validity"]], 2)
                and numbers(state["wind_rate"], 2)
                and (est is None or numbers(est, n)) and (msg is None or numbers(msg, n))
                and (est is None) == (msg is None)):
            raise ValueError(f"not a state tracker state: {state!r}")
        self.estimate = None if est is None else AircraftState(*(float(v) for v in est))
        self.last_message = None if msg is None else AircraftState(*(float(v) for v in msg))
        self.time = float(state["time"])
        self.last_validity = float(state["last_validity"])
        self.wind_rate = tuple(float(v) for v in state["wind_rate"])

    def snapshot(self) -> tuple:
        """The state as an opaque value for :meth:`restore`: what :meth:`get_state`
        holds (the states are immutable, so they are kept, not copied), without
        building a dict and lists (taken before every guidance step, to undo it)."""
        return (self.estimate, self.time, self.last_validity, self.last_message,
                self.wind_rate)

    def restore(self, snapshot: tuple) -> None:
        """Back to a :meth:`snapshot` of this object, exactly (no checks: it is ours)."""
        (self.estimate, self.time, self.last_validity, self.last_message,
         self.wind_rate) = snapshot
