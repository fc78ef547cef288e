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

from guidance_fmu.law import PARAMETERS, AircraftState, GuidanceParams, RendezvousGuidance

#: (name, unit, description) of the aircraft-state inputs, per aircraft.
_STATE_INPUTS = (
    ("north", "m", "north position"),
    ("east", "m", "east position"),
    ("v_north", "m/s", "ground velocity, north component"),
    ("v_east", "m/s", "ground velocity, east component"),
    ("heading", "rad", "nose heading, clockwise from north"),
    ("airspeed", "m/s", "true airspeed"),
)

#: (name, unit, description) of the Real outputs, in GuidanceOutput order.
OUTPUTS = (
    ("heading_rate_cmd", "rad/s", "heading-rate command for the receiver (+ = right)"),
    ("acceleration_cmd", "m/s2", "longitudinal acceleration command for the receiver"),
    ("gain", "1", "adaptive PN gain lambda in use (Eqs. 1, 8)"),
    ("gain_required", "1", "PN gain Eq. (4) requires now (clipped to +/-1e9)"),
    ("t_hat", "s", "estimated time to rendezvous (Eq. 9)"),
    ("rz_north", "m", "predicted rendezvous point, north"),
    ("rz_east", "m", "predicted rendezvous point, east"),
    ("rz_heading", "rad", "final heading constraint Psi_f (Eq. 3)"),
    ("aim_north", "m", "point PN steers at (rendezvous or look-ahead point), north"),
    ("aim_east", "m", "point PN steers at (rendezvous or look-ahead point), east"),
    ("los_angle", "rad", "line-of-sight angle phi from the PN target, CCW from east"),
    ("los_final", "rad", "final line-of-sight constraint Phi_f (Eq. 5)"),
    ("range", "m", "horizontal range from the receiver to the tanker aim point"),
    ("closure_rate", "m/s", "closure rate to the tanker aim point (+ = closing)"),
    ("target_speed", "m/s", "target airspeed of the velocity controller (Eq. 21)"),
)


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
        for who in ("receiver", "tanker"):
            for name, unit, text in _STATE_INPUTS:
                self.add_input(f"{who}_{name}", 0.0, unit, f"{who} {text}")
        self.add_input("tanker_turn_rate", 0.0, "rad/s",
                       "tanker heading rate (+ = clockwise, right turn)")
        self.add_integer_output("mode", "0 = reorientation turn (Eq. 6), 1 = PN on the "
                                "rendezvous point, 2 = PN on the look-ahead point")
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
