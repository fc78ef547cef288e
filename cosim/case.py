"""The application's case types: a rendezvous case, a run's result, the note's
rendezvous rule and the names a run records.

Both engines (the FMUs under :mod:`cosim.system`, and :mod:`cosim.reference`
in-process), the scenario files and the exports share these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from guidance_fmu import GuidanceParams, interface
from plant_models import FlightPlan, WindProfile

from .units import FPS, FT

#: The communication step a case has unless its scenario says otherwise: 80 Hz, s.
DEFAULT_STEP = 1.0 / 80.0


@dataclass
class Case:
    """One rendezvous case in SI units (see :mod:`cosim.scenario` for the file form)."""

    receiver: dict                     #: PointMassAircraft keyword arguments
    tanker: dict                       #: PointMassAircraft keyword arguments
    flight_plan: FlightPlan = field(default_factory=FlightPlan)
    wind: WindProfile = field(default_factory=WindProfile)
    guidance: GuidanceParams = field(default_factory=GuidanceParams)
    step: float = DEFAULT_STEP        #: communication step, s
    stop_time: float = 1500.0          #: s
    closure_threshold: float = 1.0 * FPS   #: |closure rate| below this ... (m/s)
    hold_time: float = 20.0            #: ... for more than this declares rendezvous (s)
    range_max: float = 100.0 * FT      #: ... while within this range of the aim point (m)
    name: str = "case"
    plant: str = "point-mass"          #: "point-mass" or "jsbsim" (6-DOF, both aircraft)
    receiver_altitude: float = 24000.0 * FT   #: m, used by the 6-DOF plant
    tanker_altitude: float = 25000.0 * FT     #: m, used by the 6-DOF plant
    #: a user's aircraft FMU in place of the plant's (cosim.aircraft_fmu.AircraftFmu)
    receiver_fmu: object = None
    tanker_fmu: object = None
    #: the datalink between the tanker and the guidance (plant_models.datalink.LinkParams);
    #: None: a perfect link, as in the note
    datalink: object = None
    #: the receiver's own navigation error (LinkParams); None: the guidance knows the
    #: receiver's true state
    navigation: object = None


#: The receiver's and the tanker's outputs :meth:`RendezvousMonitor.relative_of` takes,
#: in its order.
RELATIVE_RECEIVER = ("north", "east", "v_north", "v_east")
RELATIVE_TANKER = RELATIVE_RECEIVER + ("heading", "turn_rate")


class RendezvousMonitor:
    """The note's rendezvous rule on the aircraft states alone (no guidance
    internals): |closure rate| to the tanker's aim point below a threshold for more
    than ``hold_time``, while within ``range_max`` of it.

    The range gate is this project's addition: without it a receiver flying
    alongside 30,000 ft out at the tanker's speed (a calm, straight-tanker run of
    the Table 2 circle start) met the note's closure rule and was declared; with a
    1,000 ft gate a receiver riding 300 ft off a turning tanker was (default 100 ft)."""

    def __init__(self, threshold: float, hold_time: float, standoff_behind: float,
                 range_max: float = math.inf):
        self.threshold = threshold
        self.range_max = range_max
        self.hold_time = hold_time
        self.standoff = standoff_behind
        self.hold_start: float | None = None
        self.declared_at: float | None = None

    @classmethod
    def for_case(cls, case: Case) -> "RendezvousMonitor":
        """The monitor of ``case``'s rendezvous rule (threshold, hold time, range gate,
        the guidance's standoff behind the tanker)."""
        return cls(case.closure_threshold, case.hold_time, case.guidance.standoff_behind,
                   case.range_max)

    def relative(self, rec: dict, tnk: dict) -> tuple[float, float, float, float]:
        """(range, closure rate, east offset, north offset) of the receiver to the aim point
        (``rec`` and ``tnk`` hold the aircraft outputs by name: :meth:`relative_of`)."""
        return self.relative_of(rec["north"], rec["east"], rec["v_north"], rec["v_east"],
                                tnk["north"], tnk["east"], tnk["v_north"], tnk["v_east"],
                                tnk["heading"], tnk["turn_rate"])

    def relative_of(self, rn: float, re: float, rvn: float, rve: float, tn: float, te: float,
                    tvn: float, tve: float, psi: float, r: float
                    ) -> tuple[float, float, float, float]:
        """:meth:`relative` from the values themselves: the receiver's north, east,
        v_north, v_east, then the tanker's, its heading and its turn rate (SI; the order
        of :data:`RELATIVE_RECEIVER` and :data:`RELATIVE_TANKER`)."""
        d = self.standoff
        sin_psi = math.sin(psi)
        cos_psi = math.cos(psi)
        ae = te - d * sin_psi
        an = tn - d * cos_psi
        ave = tve - d * r * cos_psi
        avn = tvn + d * r * sin_psi
        de = ae - re
        dn = an - rn
        rng = math.hypot(de, dn)
        dve = ave - rve
        dvn = avn - rvn
        closure = -(de * dve + dn * dvn) / rng if rng > 0.0 else -math.hypot(dve, dvn)
        return rng, closure, de, dn

    def update(self, t: float, rng: float, closure: float) -> bool:
        """Feed range and closure rate at time t; True once rendezvous is declared."""
        if abs(closure) < self.threshold and rng <= self.range_max:
            if self.hold_start is None:
                self.hold_start = t
            if t - self.hold_start > self.hold_time and self.declared_at is None:
                self.declared_at = t
        else:
            self.hold_start = None
        return self.declared_at is not None


@dataclass
class Result:
    """Time series and end state of one run."""

    columns: dict                 #: name -> list of floats, SI, one entry per record
    rendezvous: bool
    time: float | None            #: when rendezvous was declared, s
    sim_time: float
    steps: int
    wall_time: float
    final: dict                   #: end-state figures, SI
    error: str | None = None      #: why the run stopped early, if it did

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf


#: Guidance outputs a run does not record: the PN geometry behind the commands.
GUIDANCE_NOT_RECORDED = ("rz_heading", "aim_north", "aim_east", "los_angle", "los_final")
_GUIDANCE_REAL = tuple(name for name, _, _ in interface.OUTPUTS
                       if name not in GUIDANCE_NOT_RECORDED)
#: The guidance outputs a run records, from the guidance FMU's interface: its Real
#: outputs in declaration order, the integer ``mode`` after the two commands.
GUIDANCE_RECORDED = _GUIDANCE_REAL[:2] + ("mode",) + _GUIDANCE_REAL[2:]
AIRCRAFT_RECORDED = ("north", "east", "heading", "airspeed", "v_north", "v_east")
#: Further outputs of the 6-DOF plant, recorded for both aircraft.
SIX_DOF_RECORDED = ("altitude", "bank", "pitch", "alpha", "beta", "throttle", "yaw")
#: JSBSim models of the 6-DOF plant: the f16 stands in for the UAV, the 737 for the
#: KC-135 (JSBSim ships no KC-135; see docs/sixdof.md).
SIX_DOF_MODELS = {"receiver": "f16", "tanker": "737"}


def aircraft_recorded(case: Case) -> tuple:
    """The aircraft outputs recorded for ``case``'s plant."""
    return AIRCRAFT_RECORDED + (SIX_DOF_RECORDED if case.plant == "jsbsim" else ())


def jsbsim_kwargs(case: Case, who: str) -> dict:
    """JSBSimAircraft keyword arguments for ``who`` ("receiver" or "tanker").

    The point-mass command lags (``turn_rate_tau``, ``accel_tau``) do not apply: the
    6-DOF airframe and its autopilot have their own dynamics.  The aircraft is
    trimmed in the wind at its start position, and both aircraft share one frame
    whose map scale is exact at the tanker's altitude."""
    kw = getattr(case, who)
    out = {k: v for k, v in kw.items()
           if k not in ("turn_rate_tau", "accel_tau", "wind_north", "wind_east")}
    wind_north, wind_east = case.wind.at(kw["north"], kw["east"])
    out.update(model=SIX_DOF_MODELS[who], altitude=getattr(case, f"{who}_altitude"),
               frame_altitude=case.tanker_altitude, wind_north=wind_north,
               wind_east=wind_east)
    return out


def end_state(rec: dict, tnk: dict, monitor: RendezvousMonitor, min_distance: float) -> dict:
    rng, closure, _, _ = monitor.relative(rec, tnk)
    dpsi = (rec["heading"] - tnk["heading"] + math.pi) % (2 * math.pi) - math.pi
    return {"distance": rng, "closure_rate": closure,
            "heading_error": abs(dpsi),
            "airspeed_error": abs(rec["airspeed"] - tnk["airspeed"]),
            "min_distance": min_distance}
