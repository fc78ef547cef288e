"""Plain-Python plant models (standard library only): aircraft, wind, flight plan."""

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
