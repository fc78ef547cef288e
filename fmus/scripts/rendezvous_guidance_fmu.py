"""RendezvousGuidance.fmu (and RendezvousGuidanceFmi3.fmu, its FMI 3.0 build): thin
co-simulation adapter over guidance_fmu.law.

Inputs are the receiver's and the tanker's states (SI).  doStep(t, h) runs one
guidance update on the inputs set for time t and advances the adaptive gain over h;
the commands it returns are the outputs after the step, to be held over the next
one (sample and hold; in a Jacobi master that is one step of delay).  Before the
first step (in Initialization Mode too) the outputs are the law's for the inputs as
they are set, at the start time, with the law's state unchanged.

Over a datalink (:mod:`guidance_fmu.link`): the inputs ``*_time_of_validity`` and
``*_valid`` (``interface.LINK_INPUTS``) say when the receiver and tanker inputs were
true and whether they hold a state yet; at their start values (-1 s, 1) the inputs
are true now and the law runs exactly as without a link.

The airspeed inputs must be > 0 (``interface.AIRSPEED_INPUTS``): a step with a zero
or negative airspeed is rejected (discard) naming the input.  Their start value is
``interface.AIRSPEED_START`` instead of 0.

Not imported by ``guidance_fmu/__init__``: only the FMU (and its build) load it.
"""

import operator

# rendezvous_fmu_base: the FMU base, beside this script in the FMU\'s resources/ (and
# in fmus/scripts/); the bridge puts that folder on sys.path before it imports us.
from rendezvous_fmu_base import FmuSlaveBase

from guidance_fmu.interface import AIRSPEED_INPUTS, AIRSPEED_START, MODE_DESCRIPTION, OUTPUTS
from guidance_fmu.interface import LINK_INPUTS
from guidance_fmu.interface import STATE_INPUTS as _STATE_INPUTS
from guidance_fmu.interface import inputs as input_variables
from guidance_fmu.law import MODE_REORIENT, PARAMETERS, AircraftState, GuidanceParams
from guidance_fmu.link import MODE_HOLD, TRACKING_PARAMETERS, LinkGuidance, TrackingParams

_LAW_PARAMETERS = frozenset(spec.name for spec in PARAMETERS)


class RendezvousGuidanceSlave(FmuSlaveBase):
    model_name = "RendezvousGuidance"
    model_description = (
        "Adaptive proportional-navigation rendezvous guidance with a rendezvous-point "
        "estimator and a coupled velocity controller (SI units)")

    def define_variables(self):
        for spec in PARAMETERS + TRACKING_PARAMETERS:
            self.add_parameter(spec.name, spec.default, spec.unit, spec.description,
                               min=spec.minimum, max=spec.maximum,
                               min_open=not spec.min_inclusive)
        for name, unit, text in input_variables():
            if name in AIRSPEED_INPUTS:
                self.add_input(name, AIRSPEED_START, unit, text, min=0.0, min_open=True)
            else:
                self.add_input(name, 0.0, unit, text)
        for name, unit, start, text in LINK_INPUTS:
            self.add_input(name, start, unit, text)
        self.add_integer_output("mode", MODE_DESCRIPTION, min=MODE_REORIENT, max=MODE_HOLD)
        for name, unit, text in OUTPUTS:
            self.add_output(name, unit, text)

    def create_model(self, params, inputs):
        law = {k: v for k, v in params.items() if k in _LAW_PARAMETERS}
        tracking = {k: v for k, v in params.items() if k not in _LAW_PARAMETERS}
        return LinkGuidance(GuidanceParams(**law), TrackingParams(**tracking))

    def set_model_state(self, model, state):
        """The law's state, checked first: ``engaged`` a boolean, ``gain`` finite
        within [gain_min, gain_max] (the law keeps it there), optionally the turn-back's
        phase and sense (``guidance_fmu/turnback.py``; checked there), and the trackers'
        (checked by the trackers)."""
        if not isinstance(state, dict) \
                or not {"engaged", "gain", "tanker_track", "receiver_track"} <= set(state) \
                or not set(state) <= set(model.get_state()):
            raise ValueError(f"not a guidance law state: {state!r}")
        engaged, gain = state["engaged"], state["gain"]
        p = model.params
        if not isinstance(engaged, bool):
            raise ValueError(f"engaged = {engaged!r} is not a boolean")
        if isinstance(gain, bool) or not isinstance(gain, (int, float)) \
                or not p.gain_min <= gain <= p.gain_max:
            raise ValueError(f"gain = {gain!r} is out of range; allowed range is "
                             f"[{p.gain_min!r}, {p.gain_max!r}] (gain_min..gain_max)")
        model.set_state(state)

    def state_outputs(self, model):
        return {"gain": model.gain}

    def initial_outputs(self, model, start_time, inputs):
        """The law's outputs for the inputs at the start time, its state unchanged
        (``LinkGuidance.evaluate``); zero commands, mode 0 and the initial gain while
        an airspeed input is not > 0 (a host that has not passed the aircraft's
        values on yet; a step would reject it)."""
        if all(inputs[name] > 0.0 for name in AIRSPEED_INPUTS):
            try:
                return vars(model.evaluate(*_law_inputs(inputs, start_time)))
            except ValueError:      # the law refuses these inputs: a step would too
                pass
        out = {name: 0.0 for name, _, _ in OUTPUTS}
        out["gain"] = model.gain
        out["mode"] = 0
        return out

    def advance(self, model, t, h, inputs):
        out = model.update(AircraftState(*_RECEIVER_INPUTS(inputs)),
                           AircraftState(*_TANKER_INPUTS(inputs)), h, t,
                           inputs["receiver_time_of_validity"], inputs["receiver_valid"] > 0.5,
                           inputs["tanker_time_of_validity"], inputs["tanker_valid"] > 0.5)
        # The law's output has exactly the FMU's outputs (OUTPUTS and mode) as its
        # fields, and their dict is its __dict__ (a frozen dataclass, fast_init): the
        # outputs mapping as it is, read only (1.1 us a step less than copying it).
        return vars(out)


# What advance reads from the inputs, in AircraftState order (made once: no names are
# built per step).
_RECEIVER_INPUTS = operator.itemgetter(*(f"receiver_{n}" for n, _, _ in _STATE_INPUTS),
                                       "receiver_turn_rate")
_TANKER_INPUTS = operator.itemgetter(*(f"tanker_{n}" for n, _, _ in _STATE_INPUTS),
                                     "tanker_turn_rate")


def _law_inputs(inputs, t):
    """The arguments of ``LinkGuidance.evaluate`` for the FMU's inputs at time ``t``."""
    return (AircraftState(*_RECEIVER_INPUTS(inputs)), AircraftState(*_TANKER_INPUTS(inputs)),
            t, inputs["receiver_time_of_validity"], inputs["receiver_valid"] > 0.5,
            inputs["tanker_time_of_validity"], inputs["tanker_valid"] > 0.5)
