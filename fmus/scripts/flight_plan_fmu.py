"""FlightPlan.fmu: thin FMI adapter over plant_models.flight_plan.FlightPlan.

A schedule of up to MAX_SEGMENTS segments (parameters ``n_segments`` and
``seg_<i>_start``, ``seg_<i>_duration``, ``seg_<i>_turn_rate``,
``seg_<i>_accel``) emits heading-rate and acceleration commands.  After
doStep(t, h) the outputs are the commands at t + h; the initial outputs are
the commands at the start time.
"""

# rendezvous_fmu_base: the FMU base, beside this script in the FMU\'s resources/ (and
# in fmus/scripts/); the bridge puts that folder on sys.path before it imports us.
from rendezvous_fmu_base import FmuSlaveBase, ParameterError

from plant_models import flight_plan

N_SEGMENTS = flight_plan.MAX_SEGMENTS


class FlightPlanSlave(FmuSlaveBase):
    model_name = "FlightPlan"
    model_description = (
        "Flight plan: schedule of non-overlapping segments (start, duration, turn rate, "
        "acceleration) emitting heading-rate and acceleration commands (SI units)"
    )

    def define_variables(self):
        self.add_integer_parameter(
            "n_segments", 0, f"Number of used segments (0 = straight flight, at most {N_SEGMENTS})",
            min=0, max=N_SEGMENTS)
        for k in range(1, N_SEGMENTS + 1):
            self.add_parameter(f"seg_{k}_start", 0.0, "s", f"Start time of segment {k}")
            self.add_parameter(f"seg_{k}_duration", 1.0, "s", f"Duration of segment {k} (> 0)")
            self.add_parameter(f"seg_{k}_turn_rate", 0.0, "rad/s",
                               f"Heading-rate command during segment {k} (+ = clockwise)")
            self.add_parameter(f"seg_{k}_accel", 0.0, "m/s2",
                               f"Acceleration command during segment {k}")
        self.add_output("heading_rate_cmd", "rad/s", "Heading-rate command (+ = clockwise, right turn)",
                        depends_on=())
        self.add_output("acceleration_cmd", "m/s2", "Longitudinal acceleration command",
                        depends_on=())

    def create_model(self, params, inputs):
        n = params["n_segments"]
        segs = []
        for k in range(1, n + 1):
            start = params[f"seg_{k}_start"]
            duration = params[f"seg_{k}_duration"]
            if not start >= 0.0:
                raise ParameterError(f"seg_{k}_start", start, ">= 0 s", "s")
            if not duration > 0.0:
                raise ParameterError(f"seg_{k}_duration", duration, "> 0 s", "s")
            segs.append((start, duration, params[f"seg_{k}_turn_rate"], params[f"seg_{k}_accel"], k))
        ordered = sorted(segs, key=lambda s: s[0])
        for prev, cur in zip(ordered, ordered[1:]):
            end = prev[0] + prev[1]
            if cur[0] < end:
                raise ParameterError(
                    f"seg_{cur[4]}_start", cur[0],
                    f">= {end!r} s, the end of segment {prev[4]} (seg_{prev[4]}_start = {prev[0]!r} s, "
                    f"seg_{prev[4]}_duration = {prev[1]!r} s): segments must not overlap",
                    "s")
        return flight_plan.FlightPlan([flight_plan.Segment(*s[:4]) for s in segs])

    def initial_outputs(self, model, start_time, inputs):
        return self._commands(model, start_time)

    def advance(self, model, t, h, inputs):
        return self._commands(model, t + h)

    @staticmethod
    def _commands(model, t):
        r, a = model.commands(t)
        return {"heading_rate_cmd": r, "acceleration_cmd": a}
