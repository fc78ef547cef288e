"""CheckedStep.fmu: a test FMU for the checks of doStep through the FMU binary
(tests/test_fmu_checked_step.py builds it with the project's build).

Its inputs have every kind of bound the FMU base declares (none, open and closed
minimum and maximum, a bound given as an int), its step size a maximum, and its one
model, a step counter, fails on demand: the input ``fault`` selects a NaN output, a
ValueError, another exception, a missing output, an output that is not a number, or
a SystemExit from the model, each after the counter has moved (so the undo shows).
"""

from rendezvous_fmu_base import FmuSlaveBase


class Counter:
    """Counts its steps; ``tick`` fails as ``fault`` says, after counting."""

    def __init__(self):
        self.n = 0

    def get_state(self):
        return {"n": self.n}

    def set_state(self, state):
        self.n = int(state["n"])

    def snapshot(self):
        return self.n

    def restore(self, snapshot):
        self.n = snapshot

    def tick(self, fault):
        self.n += 1
        if fault == 2.0:
            raise ValueError("the counter refuses this step")
        if fault == 3.0:
            raise RuntimeError("the counter broke")
        if fault == 6.0:
            raise SystemExit("the counter stopped")


class CheckedStepSlave(FmuSlaveBase):
    model_name = "CheckedStep"
    model_description = "A step counter with bounded inputs and faults on demand (tests)"
    max_step_size = 0.5

    def define_variables(self):
        self.add_input("free", 0.0, "1", "Unbounded")
        self.add_input("free2", 0.0, "1", "Unbounded too")
        self.add_input("pos", 1.0, "m/s", "> 0", min=0.0, min_open=True)
        self.add_input("band", 0.5, "1", "[-1, 1]", min=-1.0, max=1.0)
        self.add_input("open_band", 0.5, "1", "(0, 2)", min=0.0, max=2, min_open=True,
                       max_open=True)
        self.add_input("cap", 0.0, "m", "<= 3", max=3.0)
        self.add_input("fault", 0.0, "1", "0: none; 1: NaN output; 2: ValueError; "
                                          "3: RuntimeError; 4: an output missing; 5: an "
                                          "output not a number; 6: SystemExit")
        self.add_output("y", "1", "Steps plus band")
        self.add_integer_output("count", "Steps taken")

    def create_model(self, params, inputs):
        return Counter()

    def initial_outputs(self, model, start_time, inputs):
        return {"y": 0.0, "count": 0}

    def advance(self, model, t, h, inputs):
        fault = inputs["fault"]
        model.tick(fault)
        out = {"y": model.n + inputs["band"], "count": model.n}
        if fault == 1.0:
            out["y"] = float("nan")
        elif fault == 4.0:
            del out["y"]
        elif fault == 5.0:
            out["y"] = "many"
        return out
