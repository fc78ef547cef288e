"""ThirdPartyUav.fmu: an aircraft FMU as another team would write it, for the
bring-your-own-aircraft tests (tests/test_byo_aircraft.py builds it with the
project's build, so that it carries the project's FMU binary).

Its variables are named its own way (``pos_n``, ``psi_dot_cmd``, ``x0``, ...), it has
parameters of its own (``command_lag``: one lag on both commands; ``wingspan``:
declared, unused) and outputs the project does not use (``ground_speed``).  Inside it
is the project's point mass, so a run with it must equal a run with
PointMassAircraft.fmu wired through the same port map mechanism.
"""

import math

from rendezvous_fmu_base import FmuSlaveBase

from plant_models import point_mass

#: this FMU's output names -> the point mass's
_OUTPUTS = {"pos_n": "north", "pos_e": "east", "vel_n": "v_north", "vel_e": "v_east",
            "psi": "heading", "tas": "airspeed", "psi_dot": "turn_rate",
            "ground_speed": "groundspeed"}


class _Uav:
    """The point mass under this FMU's output names."""

    def __init__(self, model):
        self.model = model

    def outputs(self):
        out = self.model.outputs()
        return {mine: out[theirs] for mine, theirs in _OUTPUTS.items()}

    def get_state(self):
        return self.model.get_state()

    def set_state(self, state):
        self.model.set_state(state)


class ThirdPartyUavSlave(FmuSlaveBase):
    model_name = "ThirdPartyUav"
    model_description = "A third-party-style UAV: point mass with its own variable names"

    def define_variables(self):
        p = self.add_parameter
        p("x0", 0.0, "m", "start position, north")
        p("y0", 0.0, "m", "start position, east")
        p("psi0", 0.0, "rad", "start heading")
        p("tas0", 200.0, "m/s", "start true airspeed", min=0.0, min_open=True)
        p("max_yaw_rate", math.radians(3.0), "rad/s", "yaw-rate limit", min=0.0, min_open=True)
        p("max_accel", 1.0, "m/s2", "acceleration limit", min=0.0, min_open=True)
        p("v_min", 150.0, "m/s", "lowest airspeed", min=0.0, min_open=True)
        p("v_max", 260.0, "m/s", "highest airspeed", min=0.0, min_open=True)
        p("command_lag", 0.0, "s", "first-order lag on both commands", min=0.0)
        p("wingspan", 9.5, "m", "span (not used by the dynamics)", min=0.0)
        i = self.add_input
        i("psi_dot_cmd", 0.0, "rad/s", "yaw-rate command")
        i("a_cmd", 0.0, "m/s2", "acceleration command")
        i("wind_n", 0.0, "m/s", "wind towards north")
        i("wind_e", 0.0, "m/s", "wind towards east")
        o = self.add_output
        o("pos_n", "m", "position north")
        o("pos_e", "m", "position east")
        o("vel_n", "m/s", "ground velocity north")
        o("vel_e", "m/s", "ground velocity east")
        o("psi", "rad", "heading")
        o("tas", "m/s", "true airspeed", start=200.0)
        o("psi_dot", "rad/s", "heading rate")
        o("ground_speed", "m/s", "ground speed", start=200.0)

    def create_model(self, params, inputs):
        return _Uav(point_mass.PointMassAircraft(
            north=params["x0"], east=params["y0"], heading=params["psi0"],
            airspeed=params["tas0"], turn_rate_max=params["max_yaw_rate"],
            accel_max=params["max_accel"], airspeed_min=params["v_min"],
            airspeed_max=params["v_max"], turn_rate_tau=params["command_lag"],
            accel_tau=params["command_lag"], wind_north=inputs["wind_n"],
            wind_east=inputs["wind_e"]))

    def initial_outputs(self, model, start_time, inputs):
        return model.outputs()

    def advance(self, model, t, h, inputs):
        model.model.step(inputs["psi_dot_cmd"], inputs["a_cmd"], inputs["wind_n"],
                         inputs["wind_e"], h)
        return model.outputs()
