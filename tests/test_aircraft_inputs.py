"""Every aircraft FMU, in both FMI versions, takes the aircraft inputs declared once in
plant_models.interface: the same names, units, descriptions and start values, in order."""

import pytest

from plant_models.interface import AIRCRAFT_INPUTS


@pytest.mark.parametrize("name", ["PointMassAircraft", "PointMassAircraftFmi3",
                                  "JSBSimAircraft", "JSBSimAircraftFmi3"])
def test_each_aircraft_fmu_declares_the_shared_inputs(fmus, name):
    declared = [(v.name, v.unit, v.description, float(v.start))
                for v in fmus[name].md.modelVariables if v.causality == "input"]
    assert declared == [(n, unit, text, 0.0) for n, unit, text in AIRCRAFT_INPUTS]
