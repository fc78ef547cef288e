"""The inputs every aircraft FMU shares (``PointMassAircraft.fmu`` and
``JSBSimAircraft.fmu``): the two commands it flies and the wind it flies in, by name,
SI unit and description, declared here once so that either aircraft takes the same
connections.  Standard library only."""

from __future__ import annotations

#: (name, unit, description) of the aircraft's inputs, in declaration order; each
#: starts at 0.
AIRCRAFT_INPUTS = (
    ("heading_rate_cmd", "rad/s", "Commanded heading rate (+ = clockwise, right turn)"),
    ("acceleration_cmd", "m/s2", "Commanded longitudinal acceleration"),
    ("wind_north", "m/s", "Wind north component at the aircraft"),
    ("wind_east", "m/s", "Wind east component at the aircraft"),
)
