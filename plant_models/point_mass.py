"""Kinematic point-mass aircraft in the horizontal plane.

Units are SI throughout: metres, metres per second, radians, radians per
second, metres per second squared.  The heading ``psi`` is measured clockwise
from north and kept in [-pi, pi).  Positions are north/east in metres.

The model is deliberately simple: commanded heading rate and longitudinal
acceleration are clamped to their limits, optionally pass through first-order
lags, and are then integrated exactly over each step assuming the realized
turn rate and acceleration are held constant over the step.  The same class
flies both the receiver and the tanker.
"""

from __future__ import annotations

import math
import operator

from .finite import finite

__all__ = ["PointMassAircraft", "airspeed_envelope_problem", "wrap_heading", "sinc"]

_TWO_PI = 2.0 * math.pi

# Keys of get_state()/set_state(), in a fixed order.
_STATE_KEYS = (
    "north",
    "east",
    "heading",
    "airspeed",
    "turn_rate",
    "accel_lag",
    "accel",
    "wind_north",
    "wind_east",
)

#: The attributes that hold the state, in _STATE_KEYS order.
_STATE_ATTRIBUTES = tuple("_" + k for k in _STATE_KEYS)
_take_snapshot = operator.attrgetter(*_STATE_ATTRIBUTES)


def _state_view(key: str, doc: str) -> property:
    """A read-only property of the state's ``key``."""
    return property(operator.attrgetter("_" + key), doc=doc)


# Keys of outputs(), in a fixed order.
OUTPUT_KEYS = (
    "north",
    "east",
    "v_north",
    "v_east",
    "heading",
    "airspeed",
    "groundspeed",
    "turn_rate",
    "accel",
)


def wrap_heading(angle: float) -> float:
    """Wrap an angle in radians to the half-open interval [-pi, pi).

    Angles already inside the interval are returned unchanged (bit for bit).
    """
    if -math.pi <= angle < math.pi:
        return angle
    wrapped = math.fmod(angle + math.pi, _TWO_PI)
    if wrapped < 0.0:
        wrapped += _TWO_PI
    wrapped -= math.pi
    # Rounding can land exactly on +pi (or a hair outside the range).
    if wrapped >= math.pi:
        wrapped -= _TWO_PI
    if wrapped < -math.pi:
        wrapped = -math.pi
    return wrapped


def sinc(x: float) -> float:
    """Unnormalised sinc, sin(x)/x, equal to 1 at 0 and accurate for tiny x."""
    if abs(x) < 1e-4:
        # Taylor series; the next term (x**6/5040) is below 1e-27 here.
        x2 = x * x
        return 1.0 - x2 / 6.0 + x2 * x2 / 120.0
    return math.sin(x) / x


def airspeed_envelope_problem(airspeed_min: float, airspeed_max: float, airspeed: float,
                              airspeed_name: str = "airspeed", unit: str = ""):
    """The airspeed envelope's rules, airspeed_min < airspeed_max and ``airspeed`` (the
    initial airspeed, named ``airspeed_name``) within [airspeed_min, airspeed_max]:
    None if they hold, else (the name of the first value that breaks one, that value,
    its allowed range, with ``unit`` after each number).  Every aircraft model and
    aircraft FMU checks its envelope with this."""
    if not airspeed_min < airspeed_max:
        return "airspeed_max", airspeed_max, f"> airspeed_min = {airspeed_min!r}{unit}"
    if not airspeed_min <= airspeed <= airspeed_max:
        return (airspeed_name, airspeed,
                f"[{airspeed_min!r}, {airspeed_max!r}]{unit} (airspeed_min..airspeed_max)")
    return None


def _lagged(old: float, cmd: float, tau: float, dt: float) -> float:
    """A first-order lag of time constant ``tau`` > 0 from ``old`` towards ``cmd`` over
    ``dt``, discretised exactly for a held input."""
    return old + (cmd - old) * -math.expm1(-dt / tau)


def _require_positive(name: str, value: float) -> float:
    value = finite(name, value)
    if not value > 0.0:
        raise ValueError(f"{name} = {value!r} is out of range; allowed range is > 0 (finite)")
    return value


def _require_non_negative(name: str, value: float) -> float:
    value = finite(name, value)
    if not value >= 0.0:
        raise ValueError(f"{name} = {value!r} is out of range; allowed range is >= 0 (finite)")
    return value


class PointMassAircraft:
    """Horizontal point-mass aircraft with rate/acceleration limits and lags.

    Parameters
    ----------
    north, east:
        Initial position, m.
    heading:
        Initial heading, rad, clockwise from north (wrapped to [-pi, pi)).
    airspeed:
        Initial true airspeed, m/s; must lie in [airspeed_min, airspeed_max].
    turn_rate_max:
        Heading-rate command limit, rad/s (> 0).
    accel_max:
        Acceleration command limit, m/s2 (> 0).
    airspeed_min, airspeed_max:
        Airspeed envelope, m/s (0 < min < max).
    turn_rate_tau, accel_tau:
        First-order lag time constants, s (>= 0; 0 = perfect tracking).
    wind_north, wind_east:
        Wind assumed before the first step, m/s (only affects the initial
        ground velocity).
    """

    def __init__(
        self,
        north: float = 0.0,
        east: float = 0.0,
        heading: float = 0.0,
        airspeed: float = 204.216,
        *,
        turn_rate_max: float = math.radians(2.0),
        accel_max: float = 0.6096,
        airspeed_min: float = 182.88,
        airspeed_max: float = 243.84,
        turn_rate_tau: float = 0.0,
        accel_tau: float = 0.0,
        wind_north: float = 0.0,
        wind_east: float = 0.0,
    ) -> None:
        north = finite("north", north)
        east = finite("east", east)
        heading = finite("heading", heading)
        airspeed = finite("airspeed", airspeed)
        self.turn_rate_max = _require_positive("turn_rate_max", turn_rate_max)
        self.accel_max = _require_positive("accel_max", accel_max)
        self.airspeed_min = _require_positive("airspeed_min", airspeed_min)
        self.airspeed_max = _require_positive("airspeed_max", airspeed_max)
        problem = airspeed_envelope_problem(self.airspeed_min, self.airspeed_max, airspeed)
        if problem is not None:
            name, value, allowed = problem
            raise ValueError(f"{name} = {value!r} is out of range; allowed range is {allowed}")
        self.turn_rate_tau = _require_non_negative("turn_rate_tau", turn_rate_tau)
        self.accel_tau = _require_non_negative("accel_tau", accel_tau)
        wind_north = finite("wind_north", wind_north)
        wind_east = finite("wind_east", wind_east)

        self._initial = {
            "north": north,
            "east": east,
            "heading": wrap_heading(heading),
            "airspeed": airspeed,
            "turn_rate": 0.0,
            "accel_lag": 0.0,
            "accel": 0.0,
            "wind_north": wind_north,
            "wind_east": wind_east,
        }
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Return to the initial state given to the constructor."""
        self.set_state(self._initial)

    def get_state(self) -> dict:
        """Full internal state as a plain dict of floats (:data:`_STATE_KEYS`, each
        held as the attribute of its name with a leading underscore)."""
        return dict(zip(_STATE_KEYS, _take_snapshot(self)))

    def set_state(self, state: dict) -> None:
        """Restore a state produced by :meth:`get_state` (exact round trip)."""
        missing = [k for k in _STATE_KEYS if k not in state]
        if missing:
            raise ValueError(f"state is missing keys {missing}; expected {list(_STATE_KEYS)}")
        self.restore([finite(f"state[{k!r}]", state[k]) for k in _STATE_KEYS])

    def snapshot(self) -> tuple:
        """The state as an opaque value for :meth:`restore`: what :meth:`get_state`
        holds, in :data:`_STATE_KEYS` order, without building a dict (the FMU takes one
        before every step, to undo a rejected step; the attributes read one by one, which
        costs less than ``_take_snapshot``)."""
        return (self._north, self._east, self._heading, self._airspeed, self._turn_rate,
                self._accel_lag, self._accel, self._wind_north, self._wind_east)

    def restore(self, snapshot: tuple) -> None:
        """Back to a :meth:`snapshot` of this object, exactly (no checks: it is ours)."""
        for name, value in zip(_STATE_ATTRIBUTES, snapshot):
            setattr(self, name, value)

    # ------------------------------------------------------------- dynamics
    def step(
        self,
        heading_rate_cmd: float,
        acceleration_cmd: float,
        wind_north: float,
        wind_east: float,
        dt: float,
    ) -> None:
        """Advance the aircraft by ``dt`` seconds.

        The commands and the wind are held constant over the step.  Raises
        ValueError, without changing the state, if any input is not finite or
        if ``dt <= 0``.
        """
        # Fast path: five plain floats with a finite sum are five finite floats.
        checked = False
        if (type(heading_rate_cmd) is float and type(acceleration_cmd) is float
                and type(wind_north) is float and type(wind_east) is float
                and type(dt) is float):
            total = heading_rate_cmd + acceleration_cmd + wind_north + wind_east + dt
            checked = total - total == 0.0
        if not checked:
            # not all plain floats, a NaN or an infinity (or a sum that overflowed):
            # check and convert one by one, naming the input
            for name, value in (
                ("heading_rate_cmd", heading_rate_cmd),
                ("acceleration_cmd", acceleration_cmd),
                ("wind_north", wind_north),
                ("wind_east", wind_east),
                ("dt", dt),
            ):
                finite(name, value)
            heading_rate_cmd = float(heading_rate_cmd)
            acceleration_cmd = float(acceleration_cmd)
            wind_north = float(wind_north)
            wind_east = float(wind_east)
            dt = float(dt)
        if not dt > 0.0:
            raise ValueError(f"dt = {dt!r} is out of range; allowed range is > 0 (finite)")

        # 1. Clamp the commands to the limits.
        # min(max(x, -limit), limit), written out: the same value in every case (NaN
        # included) at a tenth of the builtins' cost
        r_max = self.turn_rate_max
        r_cmd = -r_max if -r_max > heading_rate_cmd else heading_rate_cmd
        r_cmd = r_max if r_max < r_cmd else r_cmd
        a_max = self.accel_max
        a_cmd = -a_max if -a_max > acceleration_cmd else acceleration_cmd
        a_cmd = a_max if a_max < a_cmd else a_cmd

        # 2. First-order lags (no call for a lag of 0, the default).
        tau_r = self.turn_rate_tau
        tau_a = self.accel_tau
        r = _lagged(self._turn_rate, r_cmd, tau_r, dt) if tau_r > 0.0 else r_cmd
        a_lag = _lagged(self._accel_lag, a_cmd, tau_a, dt) if tau_a > 0.0 else a_cmd

        # 3. Airspeed envelope: no acceleration pushing past a limit.
        v_old = self._airspeed
        v_max = self.airspeed_max
        v_min = self.airspeed_min
        a = a_lag
        if (v_old >= v_max and a > 0.0) or (v_old <= v_min and a < 0.0):
            a = 0.0
        v_new = v_old + a * dt
        if v_new > v_max:
            v_new = v_max
            a = (v_new - v_old) / dt
        elif v_new < v_min:
            v_new = v_min
            a = (v_new - v_old) / dt

        # 4. Air-relative path as a chord of the arc flown at constant rate.
        heading = self._heading
        half_turn = 0.5 * r * dt
        chord = 0.5 * (v_old + v_new) * dt * sinc(half_turn)
        mid_heading = heading + half_turn
        self._north += chord * math.cos(mid_heading) + wind_north * dt
        self._east += chord * math.sin(mid_heading) + wind_east * dt
        self._heading = wrap_heading(heading + r * dt)
        self._airspeed = v_new
        self._turn_rate = r
        self._accel_lag = a_lag
        self._accel = a
        self._wind_north = wind_north
        self._wind_east = wind_east

    # -------------------------------------------------------------- outputs
    north = _state_view("north", "North position, m.")
    east = _state_view("east", "East position, m.")
    heading = _state_view("heading", "Heading, rad, clockwise from north, in [-pi, pi).")
    airspeed = _state_view("airspeed", "True airspeed, m/s.")
    turn_rate = _state_view("turn_rate", "Realized heading rate over the last step, rad/s.")
    accel = _state_view("accel", "Realized longitudinal acceleration over the last step, m/s2.")

    @property
    def v_north(self) -> float:
        """Ground velocity north (air velocity plus last wind), m/s."""
        return self._airspeed * math.cos(self._heading) + self._wind_north

    @property
    def v_east(self) -> float:
        """Ground velocity east (air velocity plus last wind), m/s."""
        return self._airspeed * math.sin(self._heading) + self._wind_east

    @property
    def groundspeed(self) -> float:
        """Magnitude of the ground velocity, m/s."""
        return math.hypot(self.v_north, self.v_east)

    def outputs(self) -> dict:
        """All outputs as a dict keyed by :data:`OUTPUT_KEYS`."""
        # v_north and v_east as their properties compute them, written out (one call
        # each less on the per-step path)
        heading = self._heading
        v_north = self._airspeed * math.cos(heading) + self._wind_north
        v_east = self._airspeed * math.sin(heading) + self._wind_east
        return {
            "north": self._north,
            "east": self._east,
            "v_north": v_north,
            "v_east": v_east,
            "heading": self._heading,
            "airspeed": self._airspeed,
            "groundspeed": math.hypot(v_north, v_east),
            "turn_rate": self._turn_rate,
            "accel": self._accel,
        }

    def __repr__(self) -> str:
        return (
            f"PointMassAircraft(north={self._north!r}, east={self._east!r}, "
            f"heading={self._heading!r}, airspeed={self._airspeed!r})"
        )
