"""RendezvousGuidance.fmu: thin FMI 2.0 co-simulation adapter over guidance_fmu.law.

Inputs are the receiver's and the tanker's states (SI).  doStep(t, h) runs one
guidance update on the inputs set for time t and advances the adaptive gain over h;
the commands it returns are the outputs after the step, to be held over the next
one (sample and hold; in a Jacobi master that is one step of delay).  Before the
first step the outputs are zero.

Not imported by ``guidance_fmu/__init__``: only the FMU (and its build) load it.
"""

import os
import sys

_RESOURCES = os.path.dirname(os.path.abspath(__file__))
if _RESOURCES not in sys.path:
    sys.path.insert(0, _RESOURCES)

try:  # inside the FMU: the bundled copy of cosim/fmi_slave_base.py
    from rendezvous_fmu_base import FmuSlaveBase
except ModuleNotFoundError as _exc:  # pragma: no cover - source tree
    if _exc.name != "rendezvous_fmu_base":
        raise
    from cosim.fmi_slave_base import FmuSlaveBase

from guidance_fmu.interface import MODE_DESCRIPTION, OUTPUTS, STATE_INPUTS as _STATE_INPUTS
from guidance_fmu.interface import inputs as input_variables
from guidance_fmu.law import PARAMETERS, AircraftState, GuidanceParams, RendezvousGuidance


class RendezvousGuidanceSlave(FmuSlaveBase):
    model_name = "RendezvousGuidance"
    model_description = (
        "Adaptive proportional-navigation rendezvous guidance with a rendezvous-point "
        "estimator and a coupled velocity controller (SI units)")

    def define_variables(self):
        for spec in PARAMETERS:
            self.add_parameter(spec.name, spec.default, spec.unit, spec.description,
                               min=spec.minimum, max=spec.maximum,
                               min_open=not spec.min_inclusive)
        for name, unit, text in input_variables():
            self.add_input(name, 0.0, unit, text)
        self.add_integer_output("mode", MODE_DESCRIPTION)
        for name, unit, text in OUTPUTS:
            self.add_output(name, unit, text)

    def create_model(self, params, inputs):
        return RendezvousGuidance(GuidanceParams(**params))

    def initial_outputs(self, model, start_time, inputs):
        out = {name: 0.0 for name, _, _ in OUTPUTS}
        out["gain"] = model.gain
        out["mode"] = 0
        return out

    def advance(self, model, t, h, inputs):
        def state(who, turn_rate=0.0):
            return AircraftState(*(inputs[f"{who}_{n}"] for n, _, _ in _STATE_INPUTS),
                                 turn_rate)
        out = model.update(state("receiver"), state("tanker", inputs["tanker_turn_rate"]), h)
        values = {name: getattr(out, name) for name, _, _ in OUTPUTS}
        values["mode"] = out.mode
        return values
