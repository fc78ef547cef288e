"""The rendezvous guidance law: estimator + adaptive PN + velocity controller.

:class:`RendezvousGuidance` is the one object the FMU adapter, the in-process
reference simulation and the tests drive.  SI units throughout (m, m/s, rad, rad/s,
m/s2).  Standard library only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from . import estimator, pn, turnback, velocity
from .geometry import heading_unit
from .fastpath import clamp, fast_init

FT = 0.3048

#: Modes reported in :attr:`GuidanceOutput.mode`.
MODE_REORIENT = 0      #: Eq. (6) turn, PN not yet engaged
MODE_PN = 1            #: PN toward the rendezvous point
MODE_PN_LOOKAHEAD = 2  #: PN toward the look-ahead point on the tanker's path
MODE_TURN_BACK = 3     #: the turn-back maneuver flies (guidance_fmu/turnback.py)


class NonFiniteInputError(ValueError):
    """An input to :meth:`RendezvousGuidance.update` is NaN or infinite.

    The message names the input, e.g. ``receiver.v_north``.
    """


@dataclass(frozen=True)
class ParameterSpec:
    name: str
    unit: str
    default: float
    minimum: float
    maximum: float
    min_inclusive: bool
    description: str

    def check(self, value: float) -> None:
        low_ok = value >= self.minimum if self.min_inclusive else value > self.minimum
        if not (math.isfinite(value) and low_ok and value <= self.maximum):
            lo = "[" if self.min_inclusive else "("
            raise ValueError(
                f"guidance parameter {self.name} = {value!r} {self.unit} is out of range: "
                f"allowed {lo}{self.minimum:g}, {self.maximum:g}]")


def spec_fields(specs):
    """Class decorator: the class as a frozen dataclass with one float field per spec of
    ``specs`` (its name, its default), in their order, ahead of any field the class
    declares.  Construction checks each of those fields against its spec, then runs
    the class's own ``__post_init__`` (checks across fields), if it has one."""
    def make(cls):
        declared = cls.__dict__.get("__annotations__", {})
        cls.__annotations__ = {**{spec.name: float for spec in specs}, **declared}
        for spec in specs:
            setattr(cls, spec.name, spec.default)
        own_checks = cls.__dict__.get("__post_init__")

        def __post_init__(self) -> None:
            for spec in specs:
                spec.check(float(getattr(self, spec.name)))
            if own_checks is not None:
                own_checks(self)

        cls.__post_init__ = __post_init__
        return dataclass(frozen=True)(cls)
    return make


#: Every tunable parameter: unit, default, allowed range and meaning.
PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("kappa", "1", 1.0, 0.0, 1e3, False,
                  "adaptation rate of the PN gain, Eq. (8)"),
    ParameterSpec("k", "1", 2.0, 0.0, 1e3, False,
                  "velocity-controller gain, Eq. (21)"),
    ParameterSpec("turn_rate_max", "rad/s", math.radians(2.0), 0.0, 1.0, False,
                  "heading-rate command limit, Table 1 (2 deg/s)"),
    ParameterSpec("accel_max", "m/s2", 2.0 * FT, 0.0, 100.0, False,
                  "acceleration command limit, Table 1 (2 ft/s^2)"),
    ParameterSpec("airspeed_min", "m/s", 600.0 * FT, 0.0, 1e4, False,
                  "lower airspeed limit for the target speed, Table 1 (600 ft/s)"),
    ParameterSpec("airspeed_max", "m/s", 800.0 * FT, 0.0, 1e4, False,
                  "upper airspeed limit for the target speed, Table 1 (800 ft/s)"),
    ParameterSpec("standoff_behind", "m", 0.0, 0.0, 1e5, True,
                  "aim point distance behind the tanker along its heading"),
    ParameterSpec("lookahead_distance", "m", 5000.0 * FT, 0.0, 1e6, True,
                  "switch PN to a look-ahead point on the tanker's path once the "
                  "rendezvous point is closer than this (0 disables)"),
    ParameterSpec("gain_min", "1", 2.0, 0.0, 1e3, False,
                  "lower clamp of the adaptive PN gain (engage threshold of Eq. 4)"),
    ParameterSpec("gain_max", "1", 50.0, 0.0, 1e4, False,
                  "upper clamp of the adaptive PN gain"),
    ParameterSpec("speed_time_constant", "s", 20.0, 0.0, 1e6, True,
                  "floor |dV|/T on the magnitude of Eq. (21)'s acceleration, so that "
                  "distant receivers still follow the target speed (0 disables)"),
    ParameterSpec("stopping_fraction", "1", 0.1, 0.0, 1e6, False,
                  "rho of the stopping-distance bound on the target speed"),
) + tuple(ParameterSpec(*spec) for spec in turnback.PARAMETER_SPECS)


@spec_fields(PARAMETERS)
class GuidanceParams:
    """Tunable parameters, SI units: one float field per entry of :data:`PARAMETERS`
    (its name, its default), checked against its range."""

    def __post_init__(self) -> None:
        if self.airspeed_min >= self.airspeed_max:
            raise ValueError(
                f"guidance parameter airspeed_min = {self.airspeed_min!r} m/s must be "
                f"below airspeed_max = {self.airspeed_max!r} m/s")
        if self.gain_min >= self.gain_max:
            raise ValueError(
                f"guidance parameter gain_min = {self.gain_min!r} must be below "
                f"gain_max = {self.gain_max!r}")
        turnback.check_params(self)


@fast_init
@dataclass(frozen=True)
class AircraftState:
    """What the guidance knows of one aircraft at one instant (SI units).

    ``turn_rate`` is only used for the tanker (its current heading rate).
    """

    north: float
    east: float
    v_north: float      #: ground velocity north
    v_east: float       #: ground velocity east
    heading: float      #: nose heading, clockwise from north
    airspeed: float
    turn_rate: float = 0.0


@fast_init
@dataclass(frozen=True)
class GuidanceOutput:
    """Commands and diagnostics of one guidance update (SI units)."""

    heading_rate_cmd: float   #: rad/s, within +/- turn_rate_max
    acceleration_cmd: float   #: m/s2, within +/- accel_max
    mode: int                 #: MODE_REORIENT, MODE_PN or MODE_PN_LOOKAHEAD
    gain: float               #: adaptive PN gain lambda in use
    gain_required: float      #: lambda of Eq. (4) now, clipped to +/-1e9
    t_hat: float              #: estimated time to rendezvous, s
    rz_north: float           #: predicted rendezvous point
    rz_east: float
    rz_heading: float         #: final heading constraint Psi_f, rad
    aim_north: float          #: point PN steers at (rendezvous or look-ahead point)
    aim_east: float
    los_angle: float          #: line-of-sight angle phi from the PN target, rad
    los_final: float          #: final line-of-sight constraint Phi_f, rad
    range: float              #: receiver to tanker aim point, m
    closure_rate: float       #: -d(range)/dt, m/s (+ = closing)
    target_speed: float       #: target airspeed of the velocity controller, m/s


INPUT_FIELDS = tuple(f.name for f in fields(AircraftState))


def _check_finite(prefix: str, state: AircraftState) -> None:
    for name in INPUT_FIELDS:
        value = getattr(state, name)
        if not math.isfinite(value):
            raise NonFiniteInputError(
                f"guidance input {prefix}.{name} = {value!r} is not finite; "
                f"all inputs must be finite numbers")


_MIN_SPEED = 1.0        # m/s, floor on groundspeeds used as divisors
_DISTANCE_FLOOR = 1e-3  # m, guards Eq. (21)'s division at zero range
_GAIN_CLIP = 1e9


class RendezvousGuidance:
    """Adaptive-PN rendezvous guidance with a coupled velocity controller.

    Call :meth:`update` once per guidance step with the current receiver and tanker
    states; it returns the commands for that instant and advances the internal state
    (engaged latch, adaptive gain) over ``dt``.

    The equations the law is assembled from that have variants (the ablation study,
    ``tools/ablation.py``, reverts them to the note's printed forms) are class
    attributes: a subclass replaces one by assigning another function with the same
    arguments.  The defaults are the functions of :mod:`estimator` and :mod:`pn`.
    """

    #: Eq. (9): estimated time to rendezvous.
    time_to_rendezvous = staticmethod(estimator.time_to_rendezvous)
    #: Eq. (4): the PN gain the geometry requires.
    required_gain = staticmethod(pn.required_gain)
    #: Eq. (8): adaptation of the PN gain.
    adapt_gain = staticmethod(pn.adapt_gain)
    #: When PN lets go of the target (head-on pass).
    should_disengage = staticmethod(pn.should_disengage)

    def __init__(self, params: GuidanceParams | None = None) -> None:
        self.params = params if params is not None else GuidanceParams()
        self.reset()

    # --- internal state -------------------------------------------------------
    def reset(self) -> None:
        """Back to the initial state: not engaged, gain at gain_min."""
        self.engaged = False
        self.gain = self.params.gain_min
        self.turn_back = turnback.TurnBack()

    def get_state(self) -> dict:
        """All internal state as a plain dict (for FMU state save/restore)."""
        return {"engaged": self.engaged, "gain": self.gain, **self.turn_back.get_state()}

    def set_state(self, state: dict) -> None:
        """Restore a dict from :meth:`get_state`."""
        self.turn_back.set_state(state)            # checks its part first
        self.engaged = bool(state["engaged"])
        self.gain = float(state["gain"])

    def snapshot(self) -> tuple:
        """The state as an opaque value for :meth:`restore`: what :meth:`get_state`
        holds, without building dicts (taken before every step, to undo it)."""
        return (self.engaged, self.gain, self.turn_back.snapshot())

    def restore(self, snapshot: tuple) -> None:
        """Back to a :meth:`snapshot` of this object, exactly (no checks: it is ours)."""
        self.engaged, self.gain, turn_back = snapshot
        self.turn_back.restore(turn_back)

    # --- the law --------------------------------------------------------------
    def evaluate(self, receiver: AircraftState, tanker: AircraftState) -> GuidanceOutput:
        """What :meth:`update` gives for these states, with the internal state (engaged
        latch, gain, turn-back) left as it was: the outputs at an instant, before any
        step.  The commands do not depend on the step: only the gain's adaptation,
        made after the commands, does."""
        saved = self.snapshot()
        try:
            return self.update(receiver, tanker, 1.0)
        finally:
            self.restore(saved)

    def aim_point(self, tanker: AircraftState) -> tuple[float, float, float, float]:
        """Tanker aim point (east, north) and its ground velocity (east, north):
        the tanker position moved ``standoff_behind`` back along its heading."""
        d = self.params.standoff_behind
        ue, un = heading_unit(tanker.heading)
        # d/dt of -d*(sin psi, cos psi) = -d*r*(cos psi, -sin psi)
        return (tanker.east - d * ue, tanker.north - d * un,
                tanker.v_east - d * tanker.turn_rate * un,
                tanker.v_north + d * tanker.turn_rate * ue)

    def update(self, receiver: AircraftState, tanker: AircraftState,
               dt: float) -> GuidanceOutput:
        """Commands for the current states; advances the internal state by dt.

        Raises :class:`NonFiniteInputError` naming the input if any input is NaN or
        infinite, and ValueError if dt is not a positive finite number.  For any
        finite inputs the outputs are finite and within the command limits.
        """
        r, t = receiver, tanker
        total = (r.north + r.east + r.v_north + r.v_east + r.heading + r.airspeed
                 + r.turn_rate + t.north + t.east + t.v_north + t.v_east + t.heading
                 + t.airspeed + t.turn_rate)
        if total - total != 0.0:    # a NaN or an infinity (or a sum that overflowed)
            _check_finite("receiver", receiver)     # raises, naming the input
            _check_finite("tanker", tanker)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"guidance step dt = {dt!r} s must be a positive finite number")
        p = self.params

        rec_vg = math.hypot(receiver.v_east, receiver.v_north)
        rec_vg = _MIN_SPEED if _MIN_SPEED > rec_vg else rec_vg       # max(rec_vg, _MIN_SPEED)
        aim_e, aim_n, aim_ve, aim_vn = self.aim_point(tanker)
        tgt_vg = math.hypot(aim_ve, aim_vn)
        tgt_course = math.atan2(aim_ve, aim_vn) if tgt_vg > 0.0 else tanker.heading
        tgt_vg_floor = _MIN_SPEED if _MIN_SPEED > tgt_vg else tgt_vg  # max(tgt_vg, _MIN_SPEED)

        # Rendezvous-point estimator, Eqs. (9)-(11), (3), (5): the fields of
        # estimator.RendezvousEstimate, unpacked (psi_f = Psi_f, phi_f = Phi_f).
        t_hat, rz_e, rz_n, rz_course, psi_f, phi_f, range_tr, _, _ = \
            estimator.rendezvous_point(
                receiver.east, receiver.north, receiver.heading, rec_vg,
                aim_e, aim_n, tanker.heading, tgt_course, tgt_vg, tanker.turn_rate,
                self.time_to_rendezvous)

        # PN target: the rendezvous point, or a look-ahead point on the tanker's path.
        rel_e = receiver.east - rz_e
        rel_n = receiver.north - rz_n
        s_rz = math.hypot(rel_e, rel_n)
        mode = MODE_PN
        pt_e, pt_n = rz_e, rz_n
        if s_rz < p.lookahead_distance:
            pt_e, pt_n = pn.lookahead_point(receiver.east, receiver.north, rz_e,
                                            rz_n, rz_course, p.lookahead_distance)
            mode = MODE_PN_LOOKAHEAD
        pe = receiver.east - pt_e
        pnn = receiver.north - pt_n
        s_pn = math.hypot(pe, pnn)
        phi = math.atan2(pnn, pe)    # geometry.line_of_sight(receiver, PN target)
        phi_dot = pn.los_rate(pe, pnn, receiver.v_east, receiver.v_north)   # Eq. (2)
        gain_req = self.required_gain(receiver.heading, phi, phi_f)        # Eq. (4)

        if self.engaged and self.should_disengage(gain_req, receiver.heading, phi):
            self.engaged = False
        if not self.engaged and gain_req > 2.0:
            self.engaged = True
            self.gain = clamp(gain_req, p.gain_min, p.gain_max)
        if self.engaged:
            cmd = pn.pn_command(self.gain, phi_dot)                       # Eq. (1)
            gain_used = self.gain
            range_rate = ((pe * receiver.v_east + pnn * receiver.v_north) / s_pn
                          if s_pn > 0.0 else 0.0)
            self.gain = self.adapt_gain(self.gain, gain_req, p.kappa, range_rate,
                                        s_pn, dt, p.gain_min, p.gain_max)  # Eq. (8)
        else:
            cmd = pn.reorientation_command(p.turn_rate_max, phi, phi_f)    # Eq. (6)
            gain_used = self.gain
            mode = MODE_REORIENT
        heading_rate_cmd = clamp(cmd, -p.turn_rate_max, p.turn_rate_max)

        # Velocity controller, Eqs. (15)-(21).
        t_r = velocity.time_to_point(s_rz, rec_vg, receiver.heading, psi_f)
        range_trz = math.hypot(aim_e - rz_e, aim_n - rz_n)
        t_t = velocity.time_to_point(range_trz, tgt_vg_floor, tanker.heading, psi_f)
        v_target = velocity.limit_target_speed(
            velocity.target_speed(t_r, t_t, tanker.airspeed), tanker.airspeed,
            range_tr, p.accel_max, p.stopping_fraction, p.airspeed_min,
            p.airspeed_max)
        acceleration_cmd = velocity.acceleration_command(receiver.airspeed, v_target, s_rz,
                                                  p.k, p.accel_max, _DISTANCE_FLOOR,
                                                  p.speed_time_constant)

        if p.turnback:                                     # the addition, turnback.py
            heading_rate_cmd, acceleration_cmd = self.turn_back.step(
                p, receiver, tanker, aim_e, aim_n, heading_rate_cmd, acceleration_cmd,
                mode == MODE_REORIENT)
            if self.turn_back.phase != turnback.IDLE:
                mode = MODE_TURN_BACK

        # Diagnostics: range and closure rate to the tanker aim point.
        de = aim_e - receiver.east
        dn = aim_n - receiver.north
        rng = range_tr
        dve = aim_ve - receiver.v_east
        dvn = aim_vn - receiver.v_north
        closure = -(de * dve + dn * dvn) / rng if rng > 0.0 else -math.hypot(dve, dvn)

        return GuidanceOutput(      # positional, in field order (keywords cost 1 us)
            heading_rate_cmd,                               # heading_rate_cmd
            acceleration_cmd,                               # acceleration_cmd
            mode,                                           # mode
            gain_used,                                      # gain
            clamp(gain_req, -_GAIN_CLIP, _GAIN_CLIP),       # gain_required
            t_hat,                                          # t_hat
            rz_n,                                           # rz_north
            rz_e,                                           # rz_east
            psi_f,                                          # rz_heading
            pt_n,                                           # aim_north
            pt_e,                                           # aim_east
            phi,                                            # los_angle
            phi_f,                                          # los_final
            rng,                                            # range
            closure,                                        # closure_rate
            v_target,                                       # target_speed
        )
