"""WindField.fmu: thin FMI adapter over plant_models.wind.WindProfile.

The profile is a table of wind components against east position with
``n_points`` used entries (parameters ``east_bp_<i>``, ``wind_north_bp_<i>``,
``wind_east_bp_<i>``, i = 1..MAX_POINTS) plus a uniform part, so a new profile
needs no rebuild.  After doStep(t, h) the outputs are the wind at the position
inputs set for that step; the initial outputs use the inputs set during
initialization (the wind at the position inputs as they are set, in
Initialization Mode too).
"""

# rendezvous_fmu_base: the FMU base, beside this script in the FMU\'s resources/ (and
# in fmus/scripts/); the bridge puts that folder on sys.path before it imports us.
from rendezvous_fmu_base import FmuSlaveBase, ParameterError

from plant_models import wind

N_POINTS = wind.MAX_POINTS


class WindFieldSlave(FmuSlaveBase):
    model_name = "WindField"
    model_description = (
        "Wind field: table of wind north/east components against east position (linear "
        "interpolation, constant beyond the ends) plus a uniform wind (SI units)"
    )

    def define_variables(self):
        self.add_integer_parameter(
            "n_points", 0,
            f"Number of used table points (0 = uniform wind only, at most {N_POINTS})",
            min=0, max=N_POINTS)
        for k in range(1, N_POINTS + 1):
            self.add_parameter(f"east_bp_{k}", float(k - 1), "m",
                               f"East position of table point {k} (strictly increasing)")
        for k in range(1, N_POINTS + 1):
            self.add_parameter(f"wind_north_bp_{k}", 0.0, "m/s",
                               f"Wind north component at table point {k}")
        for k in range(1, N_POINTS + 1):
            self.add_parameter(f"wind_east_bp_{k}", 0.0, "m/s",
                               f"Wind east component at table point {k}")
        self.add_parameter("uniform_north", 0.0, "m/s", "Uniform wind north component added everywhere")
        self.add_parameter("uniform_east", 0.0, "m/s", "Uniform wind east component added everywhere")
        self.add_input("north", 0.0, "m", "North position where the wind is wanted")
        self.add_input("east", 0.0, "m", "East position where the wind is wanted")
        # the table is against east position: the north input changes nothing
        self.add_output("wind_north", "m/s", "Wind north component at the position",
                        depends_on=("east",))
        self.add_output("wind_east", "m/s", "Wind east component at the position",
                        depends_on=("east",))

    def create_model(self, params, inputs):
        n = params["n_points"]
        bps = [params[f"east_bp_{k}"] for k in range(1, n + 1)]
        for k in range(2, n + 1):
            if not bps[k - 1] > bps[k - 2]:
                raise ParameterError(
                    f"east_bp_{k}", bps[k - 1],
                    f"> east_bp_{k - 1} = {bps[k - 2]!r} m (breakpoints must be strictly increasing)",
                    "m")
        return wind.WindProfile(
            east_breakpoints=bps,
            north_values=[params[f"wind_north_bp_{k}"] for k in range(1, n + 1)],
            east_values=[params[f"wind_east_bp_{k}"] for k in range(1, n + 1)],
            uniform_north=params["uniform_north"],
            uniform_east=params["uniform_east"],
        )

    def initial_outputs(self, model, start_time, inputs):
        return self.advance(model, start_time, 0.0, inputs)

    def advance(self, model, t, h, inputs):
        wn, we = model.at(inputs["north"], inputs["east"])
        return {"wind_north": wn, "wind_east": we}
