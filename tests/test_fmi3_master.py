"""The master's access to FMI 3.0 FMUs (cosim/slave.py; fmpy's FMU3Slave): the FMI
version of each instance is read from its model description, so an FMI 3.0 instance in
a system of FMI 2.0 ones flies the same rows, bit for bit, in both step loops (the C
loop calls fmi3SetFloat64, fmi3DoStep, fmi3GetFloat64 and fmi3GetInt32); the
``--fmi-version`` option and the API's ``fmi_version`` and their errors.  The whole
system in FMI 3.0: test_fmi3_system.py.
"""

from __future__ import annotations

import dataclasses
import shutil

import pytest
from click.testing import CliRunner
from fmpy import read_model_description

import cosim
from cosim import api, cli, scenario, slave, stepper_library, system
from cosim.master import Master

@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    """The session's FMUs in one folder, stamped with the sources' fingerprint, with
    the FMI 3.0 build of the guidance (built there if the session's FMUs lack it)."""
    from fmu_support import prebuilt_fmu_dir

    d = prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("fmi3") / "fmus")
    system.ensure_fmus(d, ["RendezvousGuidance"], fmi=3)
    return d


def invoke(*args):
    res = CliRunner().invoke(cli.main, [str(a) for a in args], catch_exceptions=False)
    return res.exit_code, res.output


def short(name: str, stop_time: float, **changes):
    """Shipped scenario ``name``'s case, flown to ``stop_time``."""
    return dataclasses.replace(scenario.load(name).case, stop_time=stop_time, **changes)


def columns_of(case, fmu_dir, fmi: int, loop: str, monkeypatch) -> dict:
    monkeypatch.setenv(stepper_library.LOOP_ENV, loop)
    result = api.simulate(case, fmu_dir=fmu_dir, build=False, fmi_version=fmi)
    assert result.error is None, result.error
    return result.columns


# --- the layer on its own -----------------------------------------------------------------
def test_the_version_and_the_kinds_come_from_the_model_description(fmu_dir):
    md2 = read_model_description(str(system.fmu_file(fmu_dir, "RendezvousGuidance", 2)))
    md3 = read_model_description(str(system.fmu_file(fmu_dir, "RendezvousGuidance", 3)))
    assert (slave.version_of(md2), slave.version_of(md3)) == (2, 3)
    kinds2 = {v.name: slave.kind_of(v) for v in md2.modelVariables}
    kinds3 = {v.name: slave.kind_of(v) for v in md3.modelVariables}
    assert kinds2["mode"] == kinds3["mode"] == slave.INT          # Integer / Int32
    assert kinds2["range"] == kinds3["range"] == slave.FLOAT      # Real / Float64
    assert {v.type for v in md3.modelVariables} >= {"Float64", "Int32"}
    with pytest.raises(ValueError, match="fmiVersion '1.0'"):
        slave.version_of(dataclasses.make_dataclass("MD", [("fmiVersion", str)])("1.0"))


def test_an_fmi3_guidance_among_fmi2_fmus_flies_the_fmi2_rows_in_both_loops(fmu_dir,
                                                                           monkeypatch):
    case = short("fig2", 30.0)
    reference = columns_of(case, fmu_dir, 2, "c", monkeypatch)
    g3 = system.fmu_file(fmu_dir, "RendezvousGuidance", 3)
    declared = {v.name: v for v in read_model_description(str(g3)).modelVariables}
    starts = {v.name: v.start for v in
              read_model_description(str(system.fmu_file(fmu_dir, "RendezvousGuidance", 2)))
              .modelVariables}
    comps = system.components(case, fmu_dir)
    guidance = comps[0]
    assert guidance.name == "guidance"
    # a parameter the FMI 3.0 build does not declare must be at its FMI 2.0 start
    # value, so that both fly the same law
    for name, value in guidance.parameters.items():
        if name not in declared:
            assert float(starts[name]) == value, name
    comps[0] = dataclasses.replace(guidance, fmu=g3, parameters={
        k: v for k, v in guidance.parameters.items() if k in declared})
    for loop in ("c", "python"):
        monkeypatch.setenv(stepper_library.LOOP_ENV, loop)
        with Master(comps, system.connections(case), step=case.step) as m:
            result = system.run(case, m)
            assert m.step_loop == loop, m.step_loop_why
            assert m._instances["guidance"].slave.version == 3
            assert m._instances["receiver"].slave.version == 2
        assert result.error is None
        assert result.columns == reference, loop


# --- the option and its errors ------------------------------------------------------------
@pytest.mark.parametrize("command", ["run", "export-ssp", "sweep"])
def test_each_command_that_flies_the_fmus_takes_fmi_version(command):
    code, out = invoke(command, "--help")
    assert code == 0
    assert "--fmi-version [2|3]" in out and "[default: 2]" in out
    code, out = invoke(command, "fig2", "--fmi-version", "4", "--out", "x.ssp")
    assert code == 2 and "--fmi-version" in out and "'4' is not one of '2', '3'" in out


def test_the_api_refuses_an_fmi_version_it_does_not_run():
    with pytest.raises(ValueError, match=r"fmi_version = 4 is out of range: must be 2 or 3"):
        cosim.run("fig2", fmi_version=4)
    with pytest.raises(TypeError, match=r"fmi_version = '3' must be an integer: 2 or 3"):
        cosim.run("fig2", fmi_version="3")


def test_a_missing_fmi3_build_is_named_with_what_to_do(fmu_dir, tmp_path):
    only2 = tmp_path / "fmus"
    only2.mkdir()
    for f in fmu_dir.glob("*.fmu"):
        if not f.stem.endswith("Fmi3"):
            shutil.copy2(f, only2 / f.name)
    with pytest.raises(system.MissingFmu) as err:
        cosim.run("fig2", fmu_dir=only2, build=False, fmi_version=3)
    text = str(err.value)
    assert f"{only2 / 'RendezvousGuidanceFmi3.fmu'}, the FMI 3.0 build of RendezvousGuidance, " \
           f"is not there" in text
    assert f"'rendezvous build --fmus {only2}'" in text and "--fmi-version 2" in text
