"""JSBSimAircraft.fmu: thin FMI adapter over plant_models.jsbsim_aircraft.

The same inputs and outputs as PointMassAircraft.fmu (names and units), plus
altitude, bank, pitch, angle of attack, sideslip, throttle and yaw.  After
doStep(t, h) the outputs are the aircraft's state at t + h; h must be a whole
number of JSBSim steps (1/integration_rate s).

This is the one FMU that needs a third-party package at run time: ``jsbsim``
(PyPI), with its bundled aircraft.  It must be importable by the host's Python;
the FMU bundles only the project code (plant_models) and pythonfmu.

The aircraft is chosen by the Integer parameter ``aircraft``: 1 = f16,
2 = 737 (``plant_models.jsbsim_aircraft.MODEL_CODES``); a String parameter
would be awkward in pythonfmu.  The FMU state (get/set/serialize) is exact: it
is the list of inputs since the trim, and restoring it flies them again from
the trim (JSBSim runs are deterministic; it has no state API of its own).

Limits (each rejected with a message naming it):

* the communication step size is at most :data:`MAX_STEP_SIZE` (the model
  substeps: its cost grows with the step);
* the north/east position, as parameters and as outputs after every step, stays
  within :data:`NORTH_RANGE` and :data:`EAST_RANGE`, where the latitude/longitude
  frame under the common north/east frame does not wrap.  A step whose position
  leaves them, or jumps (a wrap), is rejected (discard, state kept).
"""

import math
# rendezvous_fmu_base: the FMU base, beside this script in the FMU\'s resources/ (and
# in fmus/scripts/); the bridge puts that folder on sys.path before it imports us.
from rendezvous_fmu_base import FmuSlaveBase, ParameterError

from plant_models.autopilot import POSITIVE_GAINS, AutopilotGains
from plant_models.interface import AIRCRAFT_INPUTS
from plant_models.point_mass import airspeed_envelope_problem

#: Autopilot gains offered as FMU parameters: name -> (unit, description).  The
#: airframe-dependent inner gains come from plant_models.jsbsim_aircraft.DEFAULT_GAINS.
_GAIN_PARAMETERS = {
    "turn_ki": ("1/s", "Autopilot: integral correction of the heading rate feeding the "
                       "coordinated-turn bank atan(V * psi_dot / g)"),
    "bank_max": ("rad", "Autopilot: bank-command limit"),
    "bank_rate_max": ("rad/s", "Autopilot: bank-command rate limit"),
    "roll_time_constant": ("s", "Autopilot: bank error to roll-rate command time constant"),
    "altitude_time_constant": ("s", "Autopilot: altitude error to climb-rate command time "
                                    "constant"),
    "altitude_ki": ("1/s2", "Autopilot: integral gain of the altitude error on the climb-rate "
                            "command"),
    "climb_rate_max": ("m/s", "Autopilot: climb-rate command limit"),
    "pitch_time_constant": ("s", "Autopilot: pitch error to pitch-rate command time constant"),
    "pitch_ki": ("1/s", "Autopilot: integral gain of the pitch loop"),
    "speed_time_constant": ("s", "Autopilot: airspeed error to acceleration demand time "
                                 "constant (throttle loop)"),
    "speed_ki": ("1/s2", "Autopilot: integral gain of the airspeed error on the acceleration "
                         "demand (throttle loop)"),
}
#: Largest communication step, s.  Measured (f16): a 10 s step takes 0.019 s at the
#: default 160 Hz and 1.1 s at the highest integration_rate, 10,000 Hz; a 1e9 s step
#: ran for minutes.  The project's scenarios step at most 1 s.
MAX_STEP_SIZE = 10.0

#: Allowed |north| and |east|, m.  The frame maps north to latitude and east to
#: longitude (plant_models.jsbsim_aircraft.frame_scales): latitude wraps at the pole,
#: pi/2 * (M + frame_altitude) = 9,951,214 m at the lowest frame_altitude (-300 m),
#: 9,963,654 m at the default (initial_north = 9.97e6 m came back as 9,957,309 m,
#: 2e7 m as -72,691 m), and longitude at pi * (N + frame_altitude) = 20,036,566 m
#: (initial_east = 2.01e7 m came back as -20,022,895 m).  The bounds keep 51 km and
#: 36 km from those, more than any aircraft flies in one MAX_STEP_SIZE step.
NORTH_RANGE = 9.9e6
EAST_RANGE = 2.0e7


class JSBSimAircraftSlave(FmuSlaveBase):
    model_name = "JSBSimAircraft"
    model_description = (
        "6-DOF aircraft on JSBSim (f16 or 737) with an inner-loop autopilot tracking the "
        "heading-rate and acceleration commands at constant altitude, in wind (SI units)"
    )
    max_step_size = MAX_STEP_SIZE

    def define_variables(self):
        from plant_models.jsbsim_aircraft import MODEL_CODES   # noqa: F401 (imports jsbsim)

        codes = ", ".join(f"{k} = {v}" for k, v in sorted(MODEL_CODES.items()))
        self.add_integer_parameter("aircraft", 1, f"JSBSim aircraft model: {codes}",
                                   min=min(MODEL_CODES), max=max(MODEL_CODES))
        p = self.add_parameter
        p("initial_north", 0.0, "m", "Initial north position in the common frame",
          min=-NORTH_RANGE, max=NORTH_RANGE)
        p("initial_east", 0.0, "m", "Initial east position in the common frame",
          min=-EAST_RANGE, max=EAST_RANGE)
        p("initial_heading", 0.0, "rad", "Initial heading, clockwise from north")
        p("initial_airspeed", 228.6, "m/s",
          "Initial true airspeed (within airspeed_min..airspeed_max)", min=0.0, min_open=True)
        p("initial_altitude", 7620.0, "m", "Initial altitude above sea level, held by the "
          "autopilot", min=-300.0, max=25000.0)
        p("turn_rate_max", math.radians(2.0), "rad/s", "Heading-rate command limit",
          min=0.0, min_open=True)
        p("accel_max", 0.6096, "m/s2", "Acceleration command limit", min=0.0, min_open=True)
        p("airspeed_min", 182.88, "m/s", "Lowest airspeed the acceleration command may reach",
          min=0.0, min_open=True)
        p("airspeed_max", 243.84, "m/s",
          "Highest airspeed the acceleration command may reach (> airspeed_min)",
          min=0.0, min_open=True)
        p("frame_altitude", 7620.0, "m", "Altitude at which the common north/east frame's map "
          "scale is exact (give all aircraft the same)", min=-300.0, max=25000.0)
        p("integration_rate", 160.0, "1/s", "JSBSim integration rate, Hz (every communication "
          "step must be a whole number of JSBSim steps)", min=10.0, max=10000.0)
        defaults = AutopilotGains()
        for name, (unit, description) in _GAIN_PARAMETERS.items():
            bounds = dict(min=0.0, min_open=True) if name in POSITIVE_GAINS else dict(min=0.0)
            p(name, getattr(defaults, name), unit, description, **bounds)

        for name, unit, description in AIRCRAFT_INPUTS:
            self.add_input(name, 0.0, unit, description)

        # At the start time the model is trimmed in the wind inputs: every output of the
        # trimmed flight may depend on them (a numerical trim: which ones change, in
        # their last digits, varies with the values); position, altitude and the
        # realized rates (zero) are the parameters'.
        wind = ("wind_north", "wind_east")

        def o(name, unit, text, start=0.0, depends_on=wind):
            self.add_output(name, unit, text, start=start, depends_on=depends_on)

        o("north", "m", "North position in the common frame", depends_on=())
        o("east", "m", "East position in the common frame", depends_on=())
        o("v_north", "m/s", "Ground velocity north")
        o("v_east", "m/s", "Ground velocity east")
        o("heading", "rad", "Heading: direction of the air-relative velocity, clockwise from "
          "north, in [-pi, pi) (as the point mass's; see yaw)")
        o("airspeed", "m/s", "True airspeed", start=228.6)
        o("groundspeed", "m/s", "Ground speed", start=228.6)
        o("turn_rate", "rad/s", "Realized heading rate over the last step", depends_on=())
        o("accel", "m/s2", "Realized airspeed rate over the last step", depends_on=())
        o("altitude", "m", "Altitude above sea level", start=7620.0, depends_on=())
        o("bank", "rad", "Bank angle phi (+ = right wing down)")
        o("pitch", "rad", "Pitch angle theta (+ = nose up)")
        o("alpha", "rad", "Angle of attack")
        o("beta", "rad", "Sideslip angle")
        o("throttle", "1", "Throttle command, the same on every engine (0..1)")
        o("yaw", "rad", "Euler yaw angle psi (nose heading), clockwise from north, in [-pi, pi)")

    def create_model(self, params, inputs):
        from plant_models import jsbsim_aircraft

        problem = airspeed_envelope_problem(params["airspeed_min"], params["airspeed_max"],
                                            params["initial_airspeed"], "initial_airspeed",
                                            " m/s")
        if problem is not None:
            raise ParameterError(*problem, "m/s")
        model = jsbsim_aircraft.MODEL_CODES.get(params["aircraft"])
        if model is None:
            raise ParameterError("aircraft", params["aircraft"],
                                 ", ".join(f"{k} ({v})" for k, v in
                                           sorted(jsbsim_aircraft.MODEL_CODES.items())))
        gains = {name: params[name] for name in _GAIN_PARAMETERS}
        return jsbsim_aircraft.JSBSimAircraft(
            model,
            north=params["initial_north"],
            east=params["initial_east"],
            heading=params["initial_heading"],
            airspeed=params["initial_airspeed"],
            altitude=params["initial_altitude"],
            turn_rate_max=params["turn_rate_max"],
            accel_max=params["accel_max"],
            airspeed_min=params["airspeed_min"],
            airspeed_max=params["airspeed_max"],
            wind_north=inputs["wind_north"],
            wind_east=inputs["wind_east"],
            gains=gains,
            rate=params["integration_rate"],
            frame_altitude=params["frame_altitude"],
        )

    def initial_outputs(self, model, start_time, inputs):
        return model.outputs()

    def advance(self, model, t, h, inputs):
        east_before = model.east
        model.step(inputs["heading_rate_cmd"], inputs["acceleration_cmd"],
                   inputs["wind_north"], inputs["wind_east"], h)
        out = model.outputs()
        check_position(out["north"], out["east"], east_before)
        return out


def check_position(north, east, east_before=None):
    """ValueError unless the position is inside the frame's range (and, given the
    east position before the step, did not jump by half the frame: a longitude wrap,
    or a crossing of the pole, which adds pi to the longitude)."""
    if not -NORTH_RANGE <= north <= NORTH_RANGE:
        raise ValueError(f"the aircraft's north position {north!r} m left the frame's range "
                         f"[{-NORTH_RANGE:.12g}, {NORTH_RANGE:.12g}] m (beyond it latitude wraps "
                         f"at the pole)")
    if not -EAST_RANGE <= east <= EAST_RANGE:
        raise ValueError(f"the aircraft's east position {east!r} m left the frame's range "
                         f"[{-EAST_RANGE:.12g}, {EAST_RANGE:.12g}] m (beyond it longitude wraps)")
    if east_before is not None and abs(east - east_before) > EAST_RANGE / 2:
        raise ValueError(f"the aircraft's east position jumped from {east_before!r} m to "
                         f"{east!r} m in one step: the latitude/longitude frame wrapped")
