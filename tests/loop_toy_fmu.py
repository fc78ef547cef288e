"""A toy FMU for the tests of the master's Initialization Mode: y = gain * u + offset,
in Initialization Mode and after every step (u as set for the step).  Two of them
wired y -> u both ways make an algebraic loop among the initial unknowns: it has the
fixed point y1 = (gain1 * offset2 + offset1) / (1 - gain1 * gain2) when
|gain1 * gain2| < 1, and none to iterate to otherwise."""

from rendezvous_fmu_base import FmuSlaveBase


class _Line:
    def __init__(self, gain, offset):
        self.gain, self.offset = gain, offset

    def y(self, u):
        return self.gain * u + self.offset


class LoopToySlave(FmuSlaveBase):
    model_name = "LoopToy"
    model_description = "y = gain * u + offset (a test FMU for algebraic loops)"

    def define_variables(self):
        self.add_parameter("gain", 0.5, "1", "gain on the input")
        self.add_parameter("offset", 0.0, "1", "offset added")
        self.add_input("u", 0.0, "1", "input")
        self.add_output("y", "1", "gain * u + offset", depends_on=("u",))

    def create_model(self, params, inputs):
        return _Line(params["gain"], params["offset"])

    def initial_outputs(self, model, start_time, inputs):
        return {"y": model.y(inputs["u"])}

    def advance(self, model, t, h, inputs):
        return {"y": model.y(inputs["u"])}
