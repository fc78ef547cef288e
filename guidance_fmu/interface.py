"""The guidance FMUs' variables: names, units and descriptions, shared by the FMI 2.0
and the FMI 3.0 adapters (``fmus/scripts/rendezvous_guidance_fmu.py`` and
``rendezvous_guidance_fmu3.py``), so that both expose the same interface over :mod:`guidance_fmu.law`.

Standard library only.  The parameters are :data:`guidance_fmu.law.PARAMETERS`.
"""

from __future__ import annotations

#: (name, unit, description) of the aircraft-state inputs, per aircraft.
STATE_INPUTS = (
    ("north", "m", "north position"),
    ("east", "m", "east position"),
    ("v_north", "m/s", "ground velocity, north component"),
    ("v_east", "m/s", "ground velocity, east component"),
    ("heading", "rad", "nose heading, clockwise from north"),
    ("airspeed", "m/s", "true airspeed"),
)

#: Inputs that must be > 0 m/s: a step with a zero or negative airspeed is rejected.
AIRSPEED_INPUTS = ("receiver_airspeed", "tanker_airspeed")
#: Their start value, m/s (670 ft/s, the Fig. 2 tanker's airspeed), so that an instance
#: stepped before its inputs are connected is not rejected for its start values.
AIRSPEED_START = 204.216

#: (name, unit, description) of the tanker's extra input.
TANKER_TURN_RATE = ("tanker_turn_rate", "rad/s",
                    "tanker heading rate (+ = clockwise, right turn)")

#: Description of the one integer output, ``mode``.
MODE_DESCRIPTION = ("0 = reorientation turn (Eq. 6), 1 = PN on the rendezvous point, "
                    "2 = PN on the look-ahead point, 3 = turn-back maneuver (turnback.py), "
                    "4 = hold course (no usable state over the datalink, see guidance_fmu.link)")

#: (name, unit, start, description) of the inputs of the link-aware guidance
#: (:mod:`guidance_fmu.link`), after :func:`inputs`.  Their start values mean a perfect
#: link: the receiver and tanker inputs are true now, and valid.
LINK_INPUTS = (
    ("receiver_turn_rate", "rad/s", 0.0,
     "receiver heading rate (+ = right); used only when receiver_time_of_validity is "
     "not negative"),
    ("receiver_time_of_validity", "s", -1.0,
     "time at which the receiver inputs were true (navigation output); negative: true now"),
    ("receiver_valid", "1", 1.0,
     "1: the receiver inputs hold a state; 0: none yet (the guidance holds course)"),
    ("tanker_time_of_validity", "s", -1.0,
     "time at which the tanker inputs were true (datalink message); negative: true now"),
    ("tanker_valid", "1", 1.0,
     "1: the tanker inputs hold a received message; 0: none yet (the guidance holds course)"),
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


def inputs():
    """(name, unit, description) of every input, in declaration order."""
    out = [(f"{who}_{name}", unit, f"{who} {text}") for who in ("receiver", "tanker")
           for name, unit, text in STATE_INPUTS]
    out.append(TANKER_TURN_RATE)
    return tuple(out)
