"""Datalink.fmu: thin FMI 2.0 adapter over plant_models.datalink.Datalink.

Between an aircraft's true state (inputs ``true_*``) and whoever uses it: the
tanker's state as the receiver gets it over a datalink, or, with navigation
settings (message rate = the communication rate, no latency, no loss), the
receiver's own state as its navigation system knows it.  doStep(t, h) takes a
message from the inputs set for t when one is due and delivers the messages that
have arrived by t + h; the outputs are then the newest message received, its time
of validity (when that state was true) and ``valid`` (1 once a message has arrived,
0 before; the state outputs are then placeholders: zeros, airspeed 1 m/s).

Parameters are checked at exitInitializationMode (a value out of range is an FMI
error in the log naming it and the range; the instance then rejects every step).
The FMU state holds the random generators', so a restored instance continues bit
for bit.
"""

# rendezvous_fmu_base: the FMU base, beside this script in the FMU\'s resources/ (and
# in fmus/scripts/); the bridge puts that folder on sys.path before it imports us.
from rendezvous_fmu_base import FmuSlaveBase

from plant_models import datalink

_STATE_TEXT = {
    "north": ("m", "north position"),
    "east": ("m", "east position"),
    "v_north": ("m/s", "ground velocity, north component"),
    "v_east": ("m/s", "ground velocity, east component"),
    "heading": ("rad", "nose heading, clockwise from north, in [-pi, pi)"),
    "airspeed": ("m/s", "true airspeed"),
    "turn_rate": ("rad/s", "heading rate (+ = clockwise, right turn)"),
}


class DatalinkSlave(FmuSlaveBase):
    model_name = "Datalink"
    model_description = (
        "Datalink or navigation error between an aircraft's true state and the guidance: "
        "message rate, latency and jitter, message loss with burst outages, noise with "
        "bias; seeded (SI units)")

    def define_variables(self):
        for spec in datalink.LINK_PARAMETERS:
            self.add_parameter(spec.name, spec.default, spec.unit, spec.description,
                               min=spec.minimum, max=spec.maximum)
        self.add_integer_parameter(
            "seed", 1, "seed of the random generators: the same seed gives the same "
            "messages", min=0, max=datalink.SEED_MAX)
        for name in datalink.STATE_FIELDS:
            unit, text = _STATE_TEXT[name]
            self.add_input(f"true_{name}", 0.0, unit, f"true {text} of the aircraft")
        for name in datalink.STATE_FIELDS:
            unit, text = _STATE_TEXT[name]
            self.add_output(name, unit, f"{text} in the newest message received",
                            depends_on=())
        # at the start time no message has arrived yet: the outputs are the
        # placeholders, whatever the inputs
        self.add_output("time_of_validity", "s",
                        "time at which the newest message's state was true", depends_on=())
        self.add_output("valid", "1", "1 once a message has arrived, 0 before", depends_on=())

    def create_model(self, params, inputs):
        return datalink.Datalink(datalink.LinkParams(**params))

    def initial_outputs(self, model, start_time, inputs):
        return model.outputs()

    def advance(self, model, t, h, inputs):
        model.step(t, h, [inputs[f"true_{name}"] for name in datalink.STATE_FIELDS])
        return model.outputs()
