"""Inner-loop autopilot of the 6-DOF aircraft (standard library only).

The guidance (and the tanker's flight plan) command a heading rate and a
longitudinal acceleration, as for the point-mass aircraft.  A 6-DOF airframe
cannot take those directly; this autopilot turns them into normalized stick,
rudder and throttle commands, at a constant altitude:

* **Coordinated turn.**  The bank angle that gives the commanded heading rate
  in a level coordinated turn is ``atan(V * psi_dot_cmd / g)``.  An integral
  correction on the heading-rate error (added to the commanded rate inside the
  atan) removes what the feed-forward misses (sideslip, flight-path angle, the
  airframe's own stability).  The bank command is limited in magnitude and
  rate, so the roll into and out of a turn is smooth; the integrator holds
  while a limit is active.  A roll-attitude loop with bank-rate feed-forward
  produces a roll-rate command, and the aileron follows it (feed-forward plus
  roll-rate feedback).  (A proportional term on the measured heading rate was
  tried and dropped: through the bank-rate feed-forward it differentiated the
  measurement and made the f16's aileron chatter.)  The rudder holds zero
  sideslip (proportional and integral on beta) and can take out an
  airframe's own yaw damper where it would fight the turn's yaw rate
  ``g sin(phi) cos(theta) / V``.
* **Altitude hold.**  Altitude error -> climb-rate command (PI, limited) ->
  flight-path correction -> pitch-attitude command -> pitch-rate command ->
  elevator, with an integrator on the pitch loop.  The extra angle of attack
  a banked turn needs (``1/cos(phi) - 1`` of the trim value) is fed forward.
* **Speed.**  The acceleration command is integrated into an airspeed
  reference (kept inside the airspeed envelope; no acceleration past a limit,
  as for the point mass).  The throttle, the same on every engine, is the trim
  throttle plus a gain times the acceleration demand: the clamped command fed
  forward plus a PI law on the airspeed error (the integral holds while the
  throttle is saturated).

The autopilot is a plain discrete-time controller: :meth:`Autopilot.update`
takes the measurements and the commands and returns the control deflections
for the next ``dt`` seconds.  It knows nothing about JSBSim; the airframe-
specific gains (how much aileron per rad/s of roll-rate error, ...) are
:class:`AutopilotGains` fields, the airframe-independent ones (time constants
and limits) too.  Units are SI: m, m/s, rad, rad/s, s; control outputs are
normalized (-1..1, throttle 0..1).

Sign conventions are JSBSim's: positive aileron rolls right, positive
elevator pitches nose down, positive rudder yaws left; bank positive right
wing down, heading rate positive clockwise (right turn).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

__all__ = ["AutopilotGains", "Measurements", "Controls", "Trim", "Autopilot", "G0",
           "POSITIVE_GAINS", "NON_NEGATIVE_GAINS"]

#: Standard gravity, m/s2.
G0 = 9.80665

#: The gains of :class:`AutopilotGains` that must be > 0 (limits and time constants),
#: and those that must be >= 0 (the integral and climb gains).
POSITIVE_GAINS = ("bank_max", "bank_rate_max", "roll_time_constant", "altitude_time_constant",
                  "climb_rate_max", "pitch_time_constant", "speed_time_constant")
NON_NEGATIVE_GAINS = ("turn_ki", "altitude_ki", "climb_gain", "pitch_ki", "speed_ki")


@dataclass(frozen=True)
class AutopilotGains:
    """Gains and limits of :class:`Autopilot` (SI units).

    The first group is airframe independent (time constants and limits); the
    second converts a rate or attitude error into a normalized control and
    depends on the airframe (see ``plant_models.jsbsim_aircraft.DEFAULT_GAINS``).
    """

    # -- turn: heading rate -> bank -------------------------------------------------
    turn_ki: float = 0.3            #: integral correction of the heading rate, 1/s
    bank_max: float = math.radians(45.0)       #: bank-command limit, rad
    bank_rate_max: float = math.radians(10.0)  #: bank-command rate limit, rad/s
    roll_time_constant: float = 0.5            #: bank error -> roll-rate command, s
    # -- altitude -----------------------------------------------------------------
    altitude_time_constant: float = 1.5        #: altitude error -> climb-rate command, s
    altitude_ki: float = 0.05                  #: integral of altitude error -> climb rate, 1/s2
    climb_rate_max: float = 10.0               #: climb-rate command limit, m/s
    climb_gain: float = 1.0                    #: rad of pitch per (m/s of climb-rate error / V)
    pitch_time_constant: float = 0.5           #: pitch error -> pitch-rate command, s
    pitch_ki: float = 0.5                      #: integral gain of the pitch loop, 1/s
    # -- speed --------------------------------------------------------------------
    speed_time_constant: float = 2.0           #: airspeed error -> acceleration demand, s
    speed_ki: float = 0.05                     #: integral of airspeed error -> accel demand, 1/s2
    # -- airframe-dependent inner gains -------------------------------------------
    aileron_per_roll_rate_cmd: float = 0.0     #: aileron (norm) per rad/s roll-rate command
    aileron_per_roll_rate: float = 1.0         #: aileron (norm) per rad/s roll-rate error
    elevator_per_pitch_rate_cmd: float = 0.0   #: elevator (norm) per rad/s pitch-rate command
    elevator_per_pitch_rate: float = -2.0      #: elevator (norm) per rad/s pitch-rate error
    rudder_per_beta: float = 0.0               #: rudder (norm) per rad sideslip (proportional)
    rudder_beta_ki: float = 0.0                #: rudder (norm) per rad*s sideslip integral
    rudder_per_yaw_rate: float = 0.0           #: rudder (norm) per rad/s yaw-rate error (damping)
    rudder_per_turn_yaw_rate: float = 0.0      #: rudder (norm) per rad/s of the turn's yaw rate
    throttle_per_accel: float = 0.1            #: throttle per m/s2 acceleration demand
    throttle_min: float = 0.0                  #: lowest throttle
    throttle_max: float = 1.0                  #: highest throttle (below afterburner, if any)

    def validated(self) -> "AutopilotGains":
        """Self, if every gain is finite and the limits make sense; else ValueError
        naming the field, its value and what is allowed."""
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"autopilot gain {f.name} = {v!r} is not finite; expected a "
                                 f"finite real")
            if f.name in POSITIVE_GAINS and not v > 0.0:
                raise ValueError(f"autopilot gain {f.name} = {v!r} is out of range; allowed "
                                 f"range is > 0")
            if f.name in NON_NEGATIVE_GAINS and not v >= 0.0:
                raise ValueError(f"autopilot gain {f.name} = {v!r} is out of range; allowed "
                                 f"range is >= 0")
        if not self.bank_max < math.radians(80.0):
            raise ValueError(f"autopilot gain bank_max = {self.bank_max!r} rad is out of range; "
                             f"allowed range is (0, 80 deg)")
        if not 0.0 <= self.throttle_min < self.throttle_max <= 1.0:
            raise ValueError(f"autopilot throttle limits [{self.throttle_min!r}, "
                             f"{self.throttle_max!r}] are out of range; allowed is "
                             f"0 <= throttle_min < throttle_max <= 1")
        return self


@dataclass
class Measurements:
    """What the autopilot reads from the airframe (SI, JSBSim sign conventions)."""

    airspeed: float      #: true airspeed, m/s
    altitude: float      #: m
    climb_rate: float    #: m/s, + up
    bank: float          #: phi, rad, + right wing down
    pitch: float         #: theta, rad, + nose up
    roll_rate: float     #: p, rad/s (body)
    pitch_rate: float    #: q, rad/s (body)
    yaw_rate: float      #: r, rad/s (body)
    heading_rate: float  #: psi_dot, rad/s, + clockwise
    beta: float          #: sideslip, rad


@dataclass
class Controls:
    """Normalized commands for the next interval (on top of nothing: the trim
    values are already included)."""

    aileron: float
    elevator: float
    rudder: float
    throttle: float


@dataclass(frozen=True)
class Trim:
    """Trimmed straight and level flight: control positions and pitch/alpha."""

    aileron: float = 0.0
    elevator: float = 0.0
    rudder: float = 0.0
    throttle: float = 0.5
    pitch: float = 0.0        #: theta at trim, rad
    alpha: float = 0.0        #: angle of attack at trim, rad


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


class Autopilot:
    """Heading-rate, altitude and acceleration tracking for one airframe.

    Parameters
    ----------
    gains:
        :class:`AutopilotGains` (checked with :meth:`AutopilotGains.validated`).
    trim:
        :class:`Trim` of straight and level flight at the initial condition.
    altitude:
        Altitude to hold, m.
    airspeed:
        Initial airspeed reference, m/s (the acceleration command moves it).
    turn_rate_max, accel_max:
        Command limits (rad/s, m/s2); commands beyond them are clamped.
    airspeed_min, airspeed_max:
        Envelope of the airspeed reference, m/s.
    """

    def __init__(self, gains: AutopilotGains, trim: Trim, altitude: float, airspeed: float, *,
                 turn_rate_max: float = math.radians(2.0), accel_max: float = 0.6096,
                 airspeed_min: float = 182.88, airspeed_max: float = 243.84) -> None:
        self.gains = gains.validated()
        for name, v in (("altitude", altitude), ("airspeed", airspeed),
                        ("turn_rate_max", turn_rate_max), ("accel_max", accel_max),
                        ("airspeed_min", airspeed_min), ("airspeed_max", airspeed_max)):
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"{name} = {v!r} is not finite; expected a finite real")
        for name, v in (("turn_rate_max", turn_rate_max), ("accel_max", accel_max),
                        ("airspeed_min", airspeed_min), ("airspeed", airspeed)):
            if not v > 0.0:
                raise ValueError(f"{name} = {v!r} is out of range; allowed range is > 0")
        if not airspeed_min < airspeed_max:
            raise ValueError(f"airspeed_max = {airspeed_max!r} is out of range; allowed range "
                             f"is > airspeed_min = {airspeed_min!r}")
        self.trim = trim
        self.altitude_cmd = float(altitude)
        self.turn_rate_max = float(turn_rate_max)
        self.accel_max = float(accel_max)
        self.airspeed_min = float(airspeed_min)
        self.airspeed_max = float(airspeed_max)
        self._initial_airspeed = float(airspeed)
        self.reset()

    def reset(self) -> None:
        """Back to the state right after construction."""
        self.airspeed_ref = _clamp(self._initial_airspeed, self.airspeed_min, self.airspeed_max)
        self.bank_cmd = 0.0
        self._turn_integral = 0.0
        self._pitch_integral = 0.0
        self._altitude_integral = 0.0
        self._beta_integral = 0.0
        self._speed_integral = 0.0
        self._last_airspeed = None
        self.accel = 0.0

    def get_state(self) -> dict:
        return {"airspeed_ref": self.airspeed_ref, "bank_cmd": self.bank_cmd,
                "turn_integral": self._turn_integral, "pitch_integral": self._pitch_integral,
                "altitude_integral": self._altitude_integral,
                "beta_integral": self._beta_integral, "speed_integral": self._speed_integral,
                "last_airspeed": self._last_airspeed, "accel": self.accel}

    def set_state(self, state: dict) -> None:
        self.airspeed_ref = state["airspeed_ref"]
        self.bank_cmd = state["bank_cmd"]
        self._turn_integral = state["turn_integral"]
        self._pitch_integral = state["pitch_integral"]
        self._altitude_integral = state["altitude_integral"]
        self._beta_integral = state["beta_integral"]
        self._speed_integral = state["speed_integral"]
        self._last_airspeed = state["last_airspeed"]
        self.accel = state["accel"]

    def update(self, m: Measurements, heading_rate_cmd: float, acceleration_cmd: float,
               dt: float) -> Controls:
        """Controls to hold for the next ``dt`` seconds (dt > 0)."""
        g = self.gains
        trim = self.trim
        v = max(m.airspeed, 1.0)

        # ---- turn: heading rate -> bank -> roll rate -> aileron
        r_cmd = _clamp(heading_rate_cmd, -self.turn_rate_max, self.turn_rate_max)
        r_err = r_cmd - m.heading_rate
        integral = self._turn_integral + g.turn_ki * r_err * dt
        r_eff = r_cmd + integral
        raw = math.atan(v * r_eff / G0)
        step = g.bank_rate_max * dt
        bank_cmd = _clamp(_clamp(raw, -g.bank_max, g.bank_max),
                          self.bank_cmd - step, self.bank_cmd + step)
        if bank_cmd == raw:                  # anti-windup: integrate only while unlimited
            self._turn_integral = integral
        bank_rate_ff = (bank_cmd - self.bank_cmd) / dt
        self.bank_cmd = bank_cmd
        p_cmd = (bank_cmd - m.bank) / g.roll_time_constant + bank_rate_ff
        aileron = (trim.aileron + g.aileron_per_roll_rate_cmd * p_cmd
                   + g.aileron_per_roll_rate * (p_cmd - m.roll_rate))

        # ---- rudder: zero sideslip, yaw damping about the turn's yaw rate
        self._beta_integral += m.beta * dt
        # body yaw rate of a coordinated level turn at the present bank
        r_turn = G0 * math.sin(m.bank) * math.cos(m.pitch) / v
        rudder = (trim.rudder + g.rudder_per_beta * m.beta
                  + g.rudder_beta_ki * self._beta_integral
                  + g.rudder_per_yaw_rate * (m.yaw_rate - r_turn)
                  + g.rudder_per_turn_yaw_rate * r_turn)

        # ---- altitude -> climb rate -> pitch -> pitch rate -> elevator
        h_err = self.altitude_cmd - m.altitude
        h_int = self._altitude_integral + g.altitude_ki * h_err * dt
        climb_raw = h_err / g.altitude_time_constant + h_int
        climb_cmd = _clamp(climb_raw, -g.climb_rate_max, g.climb_rate_max)
        if climb_cmd == climb_raw:           # anti-windup: integrate only while unlimited
            self._altitude_integral = h_int
        cos_bank = max(math.cos(m.bank), 0.2)
        pitch_cmd = (trim.pitch + trim.alpha * (1.0 / cos_bank - 1.0)
                     + g.climb_gain * (climb_cmd - m.climb_rate) / v)
        pitch_err = pitch_cmd - m.pitch
        self._pitch_integral += pitch_err * dt
        q_cmd = pitch_err / g.pitch_time_constant + g.pitch_ki * self._pitch_integral
        # q in a level turn: psi_dot * sin(phi) * cos(theta)
        q_turn = m.heading_rate * math.sin(m.bank) * math.cos(m.pitch)
        q_cmd += q_turn
        elevator = (trim.elevator + g.elevator_per_pitch_rate_cmd * q_cmd
                    + g.elevator_per_pitch_rate * (q_cmd - m.pitch_rate))

        # ---- speed: acceleration command -> airspeed reference -> throttle
        a_cmd = _clamp(acceleration_cmd, -self.accel_max, self.accel_max)
        ref = self.airspeed_ref
        if (ref >= self.airspeed_max and a_cmd > 0.0) or (ref <= self.airspeed_min and a_cmd < 0.0):
            a_cmd = 0.0
        ref = _clamp(ref + a_cmd * dt, self.airspeed_min, self.airspeed_max)
        self.airspeed_ref = ref
        if self._last_airspeed is not None:
            self.accel = (m.airspeed - self._last_airspeed) / dt
        self._last_airspeed = m.airspeed
        v_err = ref - m.airspeed
        integral = self._speed_integral + g.speed_ki * v_err * dt
        demand = a_cmd + v_err / g.speed_time_constant + integral
        throttle_raw = trim.throttle + g.throttle_per_accel * demand
        throttle = _clamp(throttle_raw, g.throttle_min, g.throttle_max)
        if throttle == throttle_raw or (throttle_raw > throttle) != (v_err > 0.0):
            self._speed_integral = integral      # no wind-up against a saturated throttle

        return Controls(_clamp(aileron, -1.0, 1.0), _clamp(elevator, -1.0, 1.0),
                        _clamp(rudder, -1.0, 1.0), throttle)
