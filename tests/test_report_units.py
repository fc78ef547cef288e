"""The units of results.csv: every recorded variable's SI unit, as the report
converts it, is the unit the FMU producing it declares in its model description.
The plants' units are a table of the report (``report.PLANT_UNITS``, so that a run
on the reference engine needs no built FMU); this test keeps it equal to the FMUs."""

from __future__ import annotations

from cosim import report
from guidance_fmu import interface


def _declared(fmu):
    return {v.name: v.unit for v in fmu.md.modelVariables
            if v.causality == "output" and v.type == "Real"}


def test_every_plant_unit_of_the_report_is_the_one_the_aircraft_fmus_declare(fmus):
    declared = {**_declared(fmus["PointMassAircraft"]), **_declared(fmus["JSBSimAircraft"])}
    wind = _declared(fmus["WindField"])
    for name, unit in report.PLANT_UNITS.items():
        fmu_unit = declared.get(name, wind.get(name))
        assert fmu_unit is not None, f"{name}: no aircraft or wind FMU output of that name"
        assert fmu_unit == unit, f"{name}: report says {unit}, the FMU declares {fmu_unit}"


def test_the_guidance_units_of_the_report_are_the_guidance_fmus(fmus):
    declared = _declared(fmus["RendezvousGuidance"])
    assert {name: unit for name, unit, _ in interface.OUTPUTS} == declared
    for name in declared:
        suffix, factor = report.column_name(f"guidance.{name}")
        assert suffix.startswith(f"guidance_{name}_") and factor > 0


def test_the_printed_summary_has_one_format():
    from cosim import report
    summary = dict.fromkeys(report.SUMMARY_FIELDS)
    summary.update(scenario="Fig. 2", plant="point-mass", rendezvous=False, sim_time_s=12.5,
                   steps=1000)
    width = 2 + max(len(label) for _, label in report.SUMMARY) + 2
    lines = {line[:width].strip(): line[width:]
             for line in report.summary_table(summary).splitlines()}
    assert lines["error"] == "none" and lines["rendezvous"] == "no"
    assert lines["time to rendezvous, s"] == "-" and lines["simulated time, s"] == "12.5"
    assert lines["steps"] == "1000"
