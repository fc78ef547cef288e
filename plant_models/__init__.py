"""Plain-Python plant models: the point-mass aircraft, wind, flight plan and datalink
use the standard library only; the 6-DOF aircraft (:mod:`.jsbsim_aircraft`) needs the
``jsbsim`` package, and is imported on its own, not from here."""

from .flight_plan import MAX_SEGMENTS, FlightPlan, Segment
from .point_mass import PointMassAircraft, sinc, wrap_heading
from .wind import MAX_POINTS, WindProfile

__all__ = [
    "PointMassAircraft",
    "WindProfile",
    "FlightPlan",
    "Segment",
    "MAX_POINTS",
    "MAX_SEGMENTS",
    "wrap_heading",
    "sinc",
]
