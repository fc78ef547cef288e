"""RendezvousGuidanceFmi3.fmu: the guidance law as an FMI 3.0 co-simulation FMU
(pythonfmu3), against the FMI 2.0 RendezvousGuidance.fmu.

Both FMUs are fed the same recorded aircraft states (the reference simulation of the
Fig. 2 start with the receiver initially flying north, so that the run goes through
all three guidance modes) in one process, and must give the same outputs.
"""

from __future__ import annotations

import dataclasses
import math
import zipfile
import xml.etree.ElementTree as ET

import pytest
from click.testing import CliRunner

from cosim import reference, scenario
from cosim.build import build_fmus
from cosim.cli import main as cli_main
from guidance_fmu import PARAMETERS, GuidanceOutput
from guidance_fmu.interface import OUTPUTS, inputs

STATE_FIELDS = ("north", "east", "v_north", "v_east", "heading", "airspeed")
REAL_OUTPUTS = [f.name for f in dataclasses.fields(GuidanceOutput) if f.name != "mode"]
H = 1.0 / 80.0
NAME = "RendezvousGuidanceFmi3"


@pytest.fixture(scope="module")
def fmu3(tmp_path_factory):
    (path,) = build_fmus(tmp_path_factory.mktemp("fmu3"), [NAME])
    assert path.name == f"{NAME}.fmu"
    return path


@pytest.fixture(scope="module")
def recorded():
    """Input dicts, one per 1/80 s over 260 s, from the reference simulation."""
    case = scenario.load("fig2").case
    case = dataclasses.replace(case, receiver=dict(case.receiver, heading=0.0),
                               stop_time=260.0 + 2 * H)
    cols = reference.simulate(case).columns
    rows = []
    for k in range(len(cols["time"]) - 1):
        row = {f"{who}_{f}": cols[f"{who}.{f}"][k] for who in ("receiver", "tanker")
               for f in STATE_FIELDS}
        dpsi = (cols["tanker.heading"][k + 1] - cols["tanker.heading"][k] + math.pi) \
            % (2 * math.pi) - math.pi
        row["tanker_turn_rate"] = dpsi / H
        rows.append(row)
    return rows


class _Fmu3:
    """An fmpy FMU3Slave with name-based access and a captured log."""

    def __init__(self, path, name="g3"):
        from fmpy import extract, read_model_description
        from fmpy.fmi3 import FMU3Slave

        unzipped = path.parent / f"{path.stem}_unzipped"
        if not unzipped.is_dir():
            extract(str(path), unzipdir=str(unzipped))
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=str(unzipped),
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(loggingOn=True, logMessage=self._log)

    def _log(self, env, status, category, message):
        self.messages.append((status, message.decode("utf-8", "replace")))

    def init(self, **params):
        self.slave.enterInitializationMode(startTime=0.0)
        if params:
            self.set(**params)
        self.slave.exitInitializationMode()

    def set(self, **values):
        self.slave.setFloat64([self.vr[k] for k in values], [float(v) for v in values.values()])

    def get(self, names):
        return list(self.slave.getFloat64([self.vr[n] for n in names]))

    def mode(self):
        return self.slave.getInt32([self.vr["mode"]])[0]

    def step(self, t, h=H):
        self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


def test_fmi3_guidance_fmu_is_clean_under_fmpy_validation(fmu3):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu3)) == []


def test_fmi3_model_description_declares_units_natively_and_matches_fmi2(fmu3, fmus):
    from fmpy import read_model_description

    with zipfile.ZipFile(fmu3) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
        files = set(zf.namelist())
    assert root.get("fmiVersion") == "3.0"
    cs = root.find("CoSimulation")
    assert cs.get("modelIdentifier") == NAME
    assert cs.get("canHandleVariableCommunicationStepSize") == "true"
    defined = {u.get("name") for u in root.iterfind("UnitDefinitions/Unit")}
    variables = {v.get("name"): v for v in root.find("ModelVariables")}
    for name, var in variables.items():
        if var.tag == "Float64":
            assert var.get("unit") in defined, name
    assert variables["mode"].tag == "Int32"
    assert variables["time"].get("causality") == "independent"
    assert root.find("UnitDefinitions/Unit[@name='m/s2']/BaseUnit").attrib == {"m": "1", "s": "-2"}
    # the same core, bundled once; no FMI 2.0 machinery, no copy of the law
    assert {"resources/rendezvous_guidance_fmu3.py", "resources/guidance_fmu/law.py",
            "resources/guidance_fmu/interface.py"} <= files
    assert not any(f.startswith(("resources/pythonfmu/", "resources/rendezvous_fmu_base"))
                   for f in files)
    assert not any(f.startswith("resources/guidance_fmu/rendezvous_guidance_fmu") for f in files)

    # the interface is the FMI 2.0 FMU's: names, causalities, units, descriptions, starts
    md2 = {v.name: v for v in read_model_description(str(fmus["RendezvousGuidance"].path))
           .modelVariables}
    md3 = {v.name: v for v in read_model_description(str(fmu3)).modelVariables
           if v.causality != "independent"}
    assert list(md3) == list(md2)
    for name, v2 in md2.items():
        v3 = md3[name]
        assert (v3.causality, v3.description) == (v2.causality, v2.description), name
        assert v3.unit == v2.unit, name
        if v2.causality == "parameter":
            assert float(v3.start) == float(v2.start), name
            assert v3.max == v2.max and v3.min == v2.min, name
    assert [p.name for p in PARAMETERS] + [n for n, _, _ in inputs()] + ["mode"] + \
        [n for n, _, _ in OUTPUTS] == list(md3)


def test_fmi3_outputs_equal_the_fmi2_fmu_over_a_scenario(fmu3, fmus, open_instances, recorded):
    """20,800 steps of 1/80 s, both FMUs in one process, every output compared."""
    g2 = open_instances(fmus["RendezvousGuidance"], "g2")
    g2.initialize({"kappa": 1.5})
    g3 = _Fmu3(fmu3)
    try:
        g3.init(kappa=1.5)
        assert g3.get(REAL_OUTPUTS) == g2.get(REAL_OUTPUTS)     # zeros, gain = gain_min
        modes = set()
        for k, row in enumerate(recorded):
            g2.set(**row)
            g3.set(**row)
            g2.step(k * H, H)
            g3.step(k * H, H)
            out2, out3 = g2.get(REAL_OUTPUTS), g3.get(REAL_OUTPUTS)
            assert out3 == out2, f"step {k}"
            mode2 = g2.slave.getInteger([g2.fmu.vr["mode"]])[0]
            assert g3.mode() == mode2, f"step {k}"
            modes.add(mode2)
        assert modes == {0, 1, 2}
        assert g3.get(["time"]) == [(len(recorded) - 1) * H + H]     # t + h of the last step
        assert not [m for s, m in g3.messages if s >= 2]
    finally:
        g3.close()


def test_fmi3_rejects_a_non_finite_input_with_discard_and_keeps_its_state(fmu3, recorded):
    from fmpy.fmi1 import FMICallException

    g3 = _Fmu3(fmu3)
    try:
        g3.init()
        good = recorded[4000]
        g3.set(**good)
        g3.step(0.0)
        before = g3.get(REAL_OUTPUTS)
        g3.set(receiver_north=float("nan"))
        with pytest.raises(FMICallException, match="discard"):
            g3.step(H)
        assert g3.get(REAL_OUTPUTS) == before
        assert any("input receiver_north = nan is not finite" in m for _, m in g3.messages)
        # a retry with a good input goes on from the same state as a law that saw it twice
        g3.set(**good)
        g3.step(H)
        from guidance_fmu import AircraftState, RendezvousGuidance
        law = RendezvousGuidance()
        rec = AircraftState(*(good[f"receiver_{f}"] for f in STATE_FIELDS))
        tnk = AircraftState(*(good[f"tanker_{f}"] for f in STATE_FIELDS), good["tanker_turn_rate"])
        law.update(rec, tnk, H)
        out = law.update(rec, tnk, H)
        assert g3.get(REAL_OUTPUTS) == [getattr(out, n) for n in REAL_OUTPUTS]
    finally:
        g3.close()


def test_fmi3_reports_a_bad_parameter_and_rejects_every_step_with_error(fmu3):
    from fmpy.fmi1 import FMICallException

    g3 = _Fmu3(fmu3)
    try:
        g3.init(gain_min=60.0)
        errors = [m for s, m in g3.messages if s == 3]
        assert any("guidance parameter gain_min = 60.0 must be below gain_max = 50.0" in m
                   for m in errors), errors
        for _ in range(2):
            with pytest.raises(FMICallException, match="error"):
                g3.step(0.0)
        assert g3.get(REAL_OUTPUTS) == [0.0] * len(REAL_OUTPUTS)
    finally:
        g3.close()


def test_rendezvous_build_builds_the_fmi3_fmu(tmp_path):
    from fmpy.validation import validate_fmu

    result = CliRunner().invoke(cli_main, ["build", "--out", str(tmp_path), NAME])
    assert result.exit_code == 0, result.output
    assert validate_fmu(str(tmp_path / f"{NAME}.fmu")) == []
    assert [p.name for p in tmp_path.iterdir()] == [f"{NAME}.fmu"]
