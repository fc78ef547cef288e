"""PointMassAircraft.fmu: thin FMI adapter over plant_models.point_mass.

Inputs are the heading-rate and acceleration commands and the wind at the
aircraft; after doStep(t, h) the outputs are the aircraft's state at t + h.
The initial outputs (read in Initialization Mode, and after exitInitializationMode
until the first step) are the state at the start time, the initial_* parameters,
with the ground velocity using the wind inputs set in Initialization Mode.
"""

import math
# rendezvous_fmu_base: the FMU base, beside this script in the FMU\'s resources/ (and
# in fmus/scripts/); the bridge puts that folder on sys.path before it imports us.
from rendezvous_fmu_base import FmuSlaveBase, ParameterError

from plant_models import point_mass
from plant_models.interface import AIRCRAFT_INPUTS


class PointMassAircraftSlave(FmuSlaveBase):
    model_name = "PointMassAircraft"
    model_description = (
        "Horizontal point-mass aircraft: clamped, lagged heading-rate and acceleration "
        "commands, airspeed envelope, exact arc integration, wind drift (SI units)"
    )

    def define_variables(self):
        p = self.add_parameter
        p("initial_north", 0.0, "m", "Initial north position")
        p("initial_east", 0.0, "m", "Initial east position")
        p("initial_heading", 0.0, "rad", "Initial heading, clockwise from north")
        p("initial_airspeed", 204.216, "m/s", "Initial true airspeed (within airspeed_min..airspeed_max)",
          min=0.0, min_open=True)
        p("turn_rate_max", math.radians(2.0), "rad/s", "Heading-rate command limit",
          min=0.0, min_open=True)
        p("accel_max", 0.6096, "m/s2", "Acceleration command limit", min=0.0, min_open=True)
        p("airspeed_min", 182.88, "m/s", "Lowest allowed airspeed", min=0.0, min_open=True)
        p("airspeed_max", 243.84, "m/s", "Highest allowed airspeed (> airspeed_min)",
          min=0.0, min_open=True)
        p("turn_rate_tau", 0.0, "s", "Time constant of the first-order turn-rate lag (0 = none)",
          min=0.0)
        p("accel_tau", 0.0, "s", "Time constant of the first-order acceleration lag (0 = none)",
          min=0.0)

        for name, unit, description in AIRCRAFT_INPUTS:
            self.add_input(name, 0.0, unit, description)

        # at the start time the state is the initial_* parameters; the ground velocity
        # adds the wind inputs
        o = self.add_output
        wind = ("wind_north", "wind_east")
        o("north", "m", "North position", depends_on=())
        o("east", "m", "East position", depends_on=())
        o("v_north", "m/s", "Ground velocity north (air velocity + wind)",
          depends_on=("wind_north",))
        o("v_east", "m/s", "Ground velocity east (air velocity + wind)",
          depends_on=("wind_east",))
        o("heading", "rad", "Heading, clockwise from north, in [-pi, pi)", depends_on=())
        o("airspeed", "m/s", "True airspeed", start=204.216, depends_on=())
        o("groundspeed", "m/s", "Ground speed", start=204.216, depends_on=wind)
        o("turn_rate", "rad/s", "Realized heading rate over the last step", depends_on=())
        o("accel", "m/s2", "Realized longitudinal acceleration over the last step",
          depends_on=())

    def create_model(self, params, inputs):
        problem = point_mass.airspeed_envelope_problem(
            params["airspeed_min"], params["airspeed_max"], params["initial_airspeed"],
            "initial_airspeed", " m/s")
        if problem is not None:
            raise ParameterError(*problem, "m/s")
        return point_mass.PointMassAircraft(
            north=params["initial_north"],
            east=params["initial_east"],
            heading=params["initial_heading"],
            airspeed=params["initial_airspeed"],
            turn_rate_max=params["turn_rate_max"],
            accel_max=params["accel_max"],
            airspeed_min=params["airspeed_min"],
            airspeed_max=params["airspeed_max"],
            turn_rate_tau=params["turn_rate_tau"],
            accel_tau=params["accel_tau"],
            wind_north=inputs["wind_north"],
            wind_east=inputs["wind_east"],
        )

    def initial_outputs(self, model, start_time, inputs):
        return model.outputs()

    def advance(self, model, t, h, inputs):
        model.step(inputs["heading_rate_cmd"], inputs["acceleration_cmd"],
                   inputs["wind_north"], inputs["wind_east"], h)
        return model.outputs()
