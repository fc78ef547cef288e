"""Every FMU's FMI 3.0 build against its FMI 2.0 build: the same FMU, declared once.

* the two model descriptions, read as the standard writes them (FMI 2.0
  ``ScalarVariable`` with a type element and ``ModelStructure/Outputs/Unknown`` by
  index; FMI 3.0 typed elements and ``Output``/``InitialUnknown`` by value
  reference), declare the same variables and the same dependencies;
* the FMI 3.0 build validates clean under fmpy;
* stepped standalone with the same parameters and inputs, under fmpy's FMI 2.0 and
  FMI 3.0 APIs, the two give the same outputs bit for bit, and a state saved by one
  restores into the other;
* in the project's FMI 3.0 C host (no Python in the host, an empty environment) the
  FMI 3.0 build gives fmpy's outputs.
"""

from __future__ import annotations

import math
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from fmu_support import FMI3_NAMES, FMU_NAMES
from test_fmu_adversarial import SCENARIOS
from test_native_host import INPUTS

#: FMI 2.0 type element -> FMI 3.0 variable element (FMI 3.0 section 2.4.7).
FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
VARIABLE_ATTRIBUTES = ("name", "valueReference", "description", "causality", "variability",
                       "initial")
TYPE_ATTRIBUTES = ("unit", "min", "max", "start", "nominal", "declaredType")
H = 0.0125


def _root(fmu):
    with zipfile.ZipFile(fmu.path) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def _fmi2_variables(root):
    """name -> (FMI 3.0 element it maps to, attributes) of an FMI 2.0 description."""
    out = {}
    for sv in root.iterfind("ModelVariables/ScalarVariable"):
        (type_elem,) = list(sv)
        attrs = {k: sv.get(k) for k in VARIABLE_ATTRIBUTES if sv.get(k) is not None}
        attrs.update({k: type_elem.get(k) for k in TYPE_ATTRIBUTES
                      if type_elem.get(k) is not None})
        out[sv.get("name")] = (FMI3_TYPE[type_elem.tag], attrs)
    return out


def _fmi3_variables(root):
    out = {}
    for var in root.find("ModelVariables"):
        attrs = {k: var.get(k) for k in VARIABLE_ATTRIBUTES + TYPE_ATTRIBUTES
                 if var.get(k) is not None}
        out[var.get("name")] = (var.tag, attrs)
    return out


def _fmi2_structure(root):
    """(part, output vr) -> its dependencies as a set of vrs (None: on every known)."""
    vrs = [sv.get("valueReference") for sv in root.iterfind("ModelVariables/ScalarVariable")]
    out = {}
    for part, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for u in root.iterfind(f"ModelStructure/{part}/Unknown"):
            deps = u.get("dependencies")
            out[tag, vrs[int(u.get("index")) - 1]] = (
                None if deps is None else {vrs[int(i) - 1] for i in deps.split()})
    return out


def _fmi3_structure(root):
    out = {}
    for node in root.find("ModelStructure"):
        deps = node.get("dependencies")
        out[node.tag, node.get("valueReference")] = None if deps is None else set(deps.split())
    return out


@pytest.mark.parametrize("name", FMU_NAMES)
def test_both_model_descriptions_declare_the_same_fmu(fmus, name):
    md2, md3 = _root(fmus[name]), _root(fmus[FMI3_NAMES[name]])
    assert (md2.get("fmiVersion"), md3.get("fmiVersion")) == ("2.0", "3.0")
    assert md3.get("modelName") == FMI3_NAMES[name] == md3.find(
        "CoSimulation").get("modelIdentifier")
    assert md3.get("instantiationToken") and md3.get("instantiationToken") != md2.get("guid")
    assert md3.get("description") == md2.get("description")
    cs2, cs3 = md2.find("CoSimulation"), md3.find("CoSimulation")
    for key2, key3 in (("needsExecutionTool", "needsExecutionTool"),
                       ("canHandleVariableCommunicationStepSize",) * 2,
                       ("canGetAndSetFMUstate", "canGetAndSetFMUState"),
                       ("canSerializeFMUstate", "canSerializeFMUState")):
        assert cs3.get(key3) == cs2.get(key2), key3
    assert cs3.get("canGetAndSetFMUState") == "true" == cs3.get("canSerializeFMUState")
    # the variables: every attribute equal, each typed as FMI 3.0 types it; time added
    v2, v3 = _fmi2_variables(md2), _fmi3_variables(md3)
    time = v3.pop("time")
    assert time[0] == "Float64" and time[1]["causality"] == "independent"
    assert time[1]["valueReference"] not in {a["valueReference"] for _, a in v2.values()}
    assert list(v3) == list(v2)
    assert v3 == v2
    # the units the variables use, defined alike
    units = {u.get("name"): u.find("BaseUnit").attrib for u in md2.iterfind("UnitDefinitions/Unit")}
    units3 = {u.get("name"): u.find("BaseUnit").attrib for u in md3.iterfind("UnitDefinitions/Unit")}
    assert {k: units3[k] for k in units} == units and units3["s"] == {"s": "1"}
    # the same dependencies, by value reference
    assert _fmi3_structure(md3) == _fmi2_structure(md2)
    assert _fmi2_structure(md2)   # every FMU has outputs


def test_every_fmi3_build_validates_clean_under_fmpy(fmus):
    from fmpy.validation import validate_fmu

    assert {n: validate_fmu(str(fmus[n].path)) for n in FMI3_NAMES.values()} == \
        {n: [] for n in FMI3_NAMES.values()}


# ------------------------------------------------------------ the two builds stepped
class _Twin:
    """One instance of a build under fmpy's API of its FMI version, by name."""

    def __init__(self, fmu, fmi, instance="x"):
        self.fmu, self.fmi = fmu, fmi
        cls = FMU2Slave if fmi == 2 else FMU3Slave
        self.s = cls(guid=fmu.md.guid, unzipDirectory=fmu.dir,
                     modelIdentifier=fmu.md.coSimulation.modelIdentifier, instanceName=instance)
        self.s.instantiate()
        self.outputs = [v for v in fmu.md.modelVariables if v.causality == "output"]

    def init(self, params, inputs):
        if self.fmi == 2:
            self.s.setupExperiment(startTime=0.0)
            self.s.enterInitializationMode()
        else:
            self.s.enterInitializationMode(startTime=0.0)
        self.set(params)
        self.set(inputs)
        self.s.exitInitializationMode()

    def set(self, values):
        for name, value in values.items():
            var = self.fmu.vars[name]
            if var.type in ("Real", "Float64"):
                (self.s.setReal if self.fmi == 2 else self.s.setFloat64)(
                    [var.valueReference], [float(value)])
            else:
                (self.s.setInteger if self.fmi == 2 else self.s.setInt32)(
                    [var.valueReference], [int(value)])

    def get(self):
        out = []
        for v in self.outputs:
            if v.type in ("Real", "Float64"):
                get = self.s.getReal if self.fmi == 2 else self.s.getFloat64
            elif v.type in ("Integer", "Int32"):
                get = self.s.getInteger if self.fmi == 2 else self.s.getInt32
            else:
                get = self.s.getBoolean
            out.append(get([v.valueReference])[0])
        return out

    def step(self, t):
        self.s.doStep(t, H)

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


def _inputs_at(inputs, k):
    """The scenario's inputs, changed a little at every step (so every step sees new
    inputs), exactly representable the same way in both runs."""
    return {n: v * (1.0 + 1e-3 * math.sin(0.1 * k)) for n, v in inputs.items()}


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmi3_build_steps_bit_identical_to_its_fmi2_twin(fmus, name):
    """160 steps with the same parameters and inputs: every output equal after every
    step; a state the FMI 2.0 build serialized at step 80 goes on in a fresh FMI 3.0
    instance exactly as both builds went on."""
    scenario = SCENARIOS[name]
    a, b = _Twin(fmus[name], 2), _Twin(fmus[FMI3_NAMES[name]], 3)
    c = _Twin(fmus[FMI3_NAMES[name]], 3, "restored")
    try:
        for twin in (a, b, c):
            twin.init(scenario["params"], scenario["inputs"])
        assert b.get() == a.get()
        rows, saved = [], None
        for k in range(160):
            if k == 80:
                saved = a.s.serializeFMUState(a.s.getFMUstate())
            for twin in (a, b):
                twin.set(_inputs_at(scenario["inputs"], k))
                twin.step(k * H)
            assert b.get() == a.get(), f"step {k}"
            rows.append(a.get())
        assert len({tuple(r) for r in rows}) > 1     # the outputs move
        c.s.setFMUState(c.s.deserializeFMUState(saved))
        for k in range(80, 160):
            c.set(_inputs_at(scenario["inputs"], k))
            c.step(k * H)
            assert c.get() == rows[k], f"restored, step {k}"
    finally:
        for twin in (a, b, c):
            twin.close()


# ------------------------------------------------------------ the FMI 3.0 C host


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmi3_build_runs_in_the_native_fmi3_host_as_under_fmpy(fmus, host3, name):
    fmu = fmus[FMI3_NAMES[name]]
    inputs, steps = INPUTS[name], 40
    reals = [v for v in fmu.md.modelVariables if v.causality == "output" and v.type == "Float64"]
    ints = [v for v in fmu.md.modelVariables if v.causality == "output" and v.type == "Int32"]
    twin = _Twin(fmu, 3)
    try:
        twin.init({}, inputs)
        ref = []
        for k in range(steps):
            twin.set(inputs)
            twin.step(k * H)
            ref.append([k * H + H] + list(twin.s.getFloat64([v.valueReference for v in reals]))
                       + [float(i) for i in twin.s.getInt32([v.valueReference for v in ints])])
    finally:
        twin.close()
    so = Path(fmu.dir) / "binaries" / "x86_64-linux" / f"{FMI3_NAMES[name]}.so"
    args = [str(host3), str(so), fmu.md.guid, str(Path(fmu.dir) / "resources") + "/", repr(H),
            str(steps), ",".join(str(v.valueReference) for v in reals),
            ",".join(str(v.valueReference) for v in ints),
            *(f"{fmu.vr[n]}={v!r}" for n, v in inputs.items())]
    proc = subprocess.run(args, capture_output=True, text=True, env={}, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rows = [[float(x) for x in line.split("\t")[1:]] for line in proc.stdout.splitlines()
            if line.startswith("row")]
    assert rows == ref
    assert proc.stdout.rstrip().endswith("done")


@pytest.mark.parametrize("fmi", [2, 3])
def test_both_builds_step_by_one_route(fmus, fmi):
    """Once stepped, the getters of the outputs and the setter of the inputs run no
    Python in either build, and each doStep takes the one route: the base's step
    (every check), called by the binary, then the script's advance."""
    from fmu_support import PythonCalls
    from test_fmu_real_buffer import HOT_STEP, ROUTE_FILES

    name = "RendezvousGuidance" if fmi == 2 else FMI3_NAMES["RendezvousGuidance"]
    scenario = SCENARIOS["RendezvousGuidance"]
    twin = _Twin(fmus[name], fmi)
    try:
        twin.init(scenario["params"], scenario["inputs"])
        twin.step(0.0)
        vr = twin.fmu.vr
        inputs = [vr[n] for n in scenario["inputs"]]
        values = [v * 1.001 for v in scenario["inputs"].values()]
        with PythonCalls() as calls:
            twin.get()
            (twin.s.setReal if fmi == 2 else twin.s.setFloat64)(inputs, values)
        assert calls.names == []
        with PythonCalls(ROUTE_FILES) as calls:
            twin.step(H)
        assert calls.names == HOT_STEP
    finally:
        twin.close()
