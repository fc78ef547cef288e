"""The guidance over a datalink: the law fed with estimates of now, and a course held
when there is nothing to estimate from.

:class:`LinkGuidance` wraps :class:`guidance_fmu.law.RendezvousGuidance`.  Each input
state (receiver, tanker) comes with a time of validity and a valid flag:

* time of validity < 0 (the default of the guidance FMU's inputs): the state is true
  now, as the note assumes; it goes to the law unchanged.  With both states so, the
  law runs exactly as without this module (bit for bit).
* time of validity >= 0: the state is a message, true at that time.  A
  :class:`guidance_fmu.tracking.StateTracker` per aircraft brings it forward to now
  and filters its noise; the law gets the estimate.
* **Holding course.**  While a state is not usable, the guidance commands a zero
  heading rate and a zero acceleration (the receiver flies straight at its airspeed)
  and reports mode :data:`MODE_HOLD`.  A state is not usable before its first message
  (valid flag 0) and, for the tanker, once its newest message is older than
  ``coast_limit`` (default 30 s).  Up to that age the law steers on the
  dead-reckoned tanker (its last known turn rate and airspeed): a tanker flying a
  steady turn or a straight leg is then predicted exactly; one that changes its turn
  during the outage is not, by up to its turn-rate change times the outage's length.
  The limit trades that error against flying blind: at 1 deg/s of unannounced turn,
  30 s of dead reckoning is 30 deg of heading, the most a rendezvous geometry can
  be wrong by and still be recovered by the law.  The adaptive gain and the engaged
  latch are kept through a hold, and the law continues when messages come back.
  (The receiver's own navigation has no coast limit: its messages come at every step.)

Standard library only.
"""

from __future__ import annotations

import math

from .law import (AircraftState, GuidanceOutput, GuidanceParams, ParameterSpec,
                  RendezvousGuidance, spec_fields)
from .tracking import FilterTimes, StateTracker

#: Mode reported while the course is held (no usable tanker or receiver state).
MODE_HOLD = 4


def _seconds(name: str, default: float, description: str) -> ParameterSpec:
    """A tracking parameter: a time in s, from 0 to 10,000 s."""
    return ParameterSpec(name, "s", default, 0.0, 1e4, True, description)


#: The tracking parameters of the link-aware guidance: default, meaning (each a time
#: in s, range [0, 1e4]).
TRACKING_PARAMETERS: tuple[ParameterSpec, ...] = (
    _seconds("tanker_position_tau", 20.0,
             "time constant of the tanker position filter (0 = none)"),
    _seconds("tanker_velocity_tau", 0.0,
             "time constant of the tanker ground-velocity filter (0 = none)"),
    _seconds("tanker_heading_tau", 5.0,
             "time constant of the tanker heading filter (0 = none)"),
    _seconds("tanker_airspeed_tau", 2.0,
             "time constant of the tanker airspeed filter (0 = none)"),
    _seconds("tanker_wind_rate_tau", 0.5,
             "time constant of the estimate of the rate of change of the wind at "
             "the tanker (0 = wind held constant)"),
    _seconds("receiver_position_tau", 20.0,
             "time constant of the receiver's own position filter (0 = none)"),
    _seconds("coast_limit", 30.0,
             "hold course once the newest tanker message is older than this"),
)


@spec_fields(TRACKING_PARAMETERS)
class TrackingParams:
    """Tracking settings, SI: one float field per entry of :data:`TRACKING_PARAMETERS`,
    checked against its range."""


class LinkGuidance:
    """The rendezvous law behind two state trackers; see the module docstring."""

    def __init__(self, params: GuidanceParams | None = None,
                 tracking: TrackingParams | None = None) -> None:
        self.law = RendezvousGuidance(params)
        self.tracking = tracking if tracking is not None else TrackingParams()
        k = self.tracking
        self.tanker_track = StateTracker(FilterTimes(
            k.tanker_position_tau, k.tanker_velocity_tau, k.tanker_heading_tau,
            k.tanker_airspeed_tau, k.tanker_wind_rate_tau))
        self.receiver_track = StateTracker(FilterTimes(position=k.receiver_position_tau))

    @property
    def params(self) -> GuidanceParams:
        return self.law.params

    @property
    def gain(self) -> float:
        return self.law.gain

    def reset(self) -> None:
        self.law.reset()
        self.tanker_track.reset()
        self.receiver_track.reset()

    def update(self, receiver: AircraftState, tanker: AircraftState, dt: float,
               t: float = 0.0, receiver_validity: float = -1.0, receiver_valid: bool = True,
               tanker_validity: float = -1.0, tanker_valid: bool = True) -> GuidanceOutput:
        """Commands at time ``t``; advances the law by ``dt``.  ``*_validity`` < 0: the
        state is true now; else the time it was true, ``*_valid`` False: no state yet."""
        if receiver_validity < 0.0 and tanker_validity < 0.0:
            return self.law.update(receiver, tanker, dt)
        if not (math.isfinite(t) and math.isfinite(receiver_validity)
                and math.isfinite(tanker_validity)):
            raise ValueError(f"time t = {t!r} s and the times of validity "
                             f"({receiver_validity!r}, {tanker_validity!r} s) must be finite")
        rec = self._estimate(self.receiver_track, receiver, receiver_validity,
                             receiver_valid, t, math.inf)
        tnk = self._estimate(self.tanker_track, tanker, tanker_validity, tanker_valid, t,
                             self.tracking.coast_limit)
        if rec is None or tnk is None:
            return self.hold()
        return self.law.update(rec, tnk, dt)

    def evaluate(self, receiver: AircraftState, tanker: AircraftState, t: float = 0.0,
                 receiver_validity: float = -1.0, receiver_valid: bool = True,
                 tanker_validity: float = -1.0, tanker_valid: bool = True) -> GuidanceOutput:
        """What :meth:`update` gives for these inputs at ``t``, with the internal state
        left as it was: the outputs at an instant, before any step (the FMU's outputs
        in Initialization Mode).  The commands do not depend on the step: only the
        gain's adaptation, made after the commands, does."""
        saved = self.snapshot()
        try:
            return self.update(receiver, tanker, 1.0, t, receiver_validity, receiver_valid,
                               tanker_validity, tanker_valid)
        finally:
            self.restore(saved)

    @staticmethod
    def _estimate(track, state, validity, valid, t, coast_limit):
        if validity < 0.0:
            return state
        if not valid:
            return None
        if validity > t:
            raise ValueError(f"a time of validity {validity!r} s is after now, t = {t!r} s")
        estimate = track.update(state, validity, t)
        return None if t - track.last_validity > coast_limit else estimate

    def hold(self) -> GuidanceOutput:
        """Hold course: zero commands, mode :data:`MODE_HOLD`, the law's gain; the
        geometry outputs are zero (nothing to compute them from)."""
        return GuidanceOutput(0.0, 0.0, MODE_HOLD, self.law.gain, 0.0, 0.0, 0.0, 0.0, 0.0,
                              0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    # --- internal state -------------------------------------------------------------
    def get_state(self) -> dict:
        """All internal state as a plain dict (the law's keys, and the trackers')."""
        return dict(self.law.get_state(), tanker_track=self.tanker_track.get_state(),
                    receiver_track=self.receiver_track.get_state())

    def set_state(self, state: dict) -> None:
        """Restore a dict from :meth:`get_state`; ValueError, nothing changed, if a
        tracker's part is not one."""
        tanker = StateTracker(self.tanker_track.times)
        tanker.set_state(state["tanker_track"])
        receiver = StateTracker(self.receiver_track.times)
        receiver.set_state(state["receiver_track"])
        self.law.set_state({k: v for k, v in state.items()
                            if k not in ("tanker_track", "receiver_track")})
        self.tanker_track, self.receiver_track = tanker, receiver

    def snapshot(self) -> tuple:
        """The state as an opaque value for :meth:`restore`: what :meth:`get_state`
        holds, without its dicts and checks (the FMU takes one before every step, to
        undo a rejected step: 0.27 us where :meth:`get_state` takes 5.6 us)."""
        return (self.law.snapshot(), self.tanker_track.snapshot(),
                self.receiver_track.snapshot())

    def restore(self, snapshot: tuple) -> None:
        """Back to a :meth:`snapshot` of this object, exactly (no checks: it is ours)."""
        law, tanker, receiver = snapshot
        self.law.restore(law)
        self.tanker_track.restore(tanker)
        self.receiver_track.restore(receiver)
