"""The airspeed envelope (airspeed_min < airspeed_max, the initial airspeed within them)
is one rule, checked alike by both aircraft models and named in each one's terms."""

import pytest

from plant_models.jsbsim_aircraft import JSBSimAircraft
from plant_models.point_mass import PointMassAircraft, airspeed_envelope_problem


@pytest.mark.parametrize("vmin, vmax, v, expected", [
    (180.0, 240.0, 200.0, None),
    (180.0, 240.0, 180.0, None),
    (180.0, 240.0, 240.0, None),
    (240.0, 240.0, 240.0, ("airspeed_max", 240.0, "> airspeed_min = 240.0")),
    (180.0, 240.0, 250.0,
     ("airspeed", 250.0, "[180.0, 240.0] (airspeed_min..airspeed_max)")),
    (180.0, 240.0, 179.5,
     ("airspeed", 179.5, "[180.0, 240.0] (airspeed_min..airspeed_max)")),
])
def test_the_envelope_names_the_first_value_that_breaks_it(vmin, vmax, v, expected):
    assert airspeed_envelope_problem(vmin, vmax, v) == expected


def test_the_envelope_speaks_the_callers_names_and_unit():
    assert airspeed_envelope_problem(180.0, 240.0, 250.0, "initial_airspeed", " m/s") == (
        "initial_airspeed", 250.0, "[180.0, 240.0] m/s (airspeed_min..airspeed_max)")
    assert airspeed_envelope_problem(240.0, 200.0, 220.0, "initial_airspeed", " m/s") == (
        "airspeed_max", 200.0, "> airspeed_min = 240.0 m/s")


@pytest.mark.parametrize("kw, message", [
    (dict(airspeed=250.0, airspeed_min=180.0, airspeed_max=240.0),
     "airspeed = 250.0 is out of range; allowed range is [180.0, 240.0] "
     "(airspeed_min..airspeed_max)"),
    (dict(airspeed=200.0, airspeed_min=240.0, airspeed_max=200.0),
     "airspeed_max = 200.0 is out of range; allowed range is > airspeed_min = 240.0"),
])
def test_both_aircraft_models_reject_a_breach_with_the_same_message(kw, message):
    with pytest.raises(ValueError) as point_mass:
        PointMassAircraft(**kw)
    assert str(point_mass.value) == message
    with pytest.raises(ValueError) as sixdof:
        JSBSimAircraft("f16", **kw)
    assert str(sixdof.value) == message
