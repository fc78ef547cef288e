"""SSP in (``rendezvous run-ssp``, cosim.interop.ssp_run): the project's own exports
round-trip to the bit, a system without the rendezvous components runs to its stop
time, parameter bindings follow SSP 1.0 (order, levels, prefix, inline sets, units,
unknown names ignored), and every bad or unsupported SSP is one line, exit 2."""

from __future__ import annotations

import dataclasses
import json
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from click.testing import CliRunner

from cosim import cli, scenario, system
from cosim.interop import ssp, ssp_run
from cosim.master import Component, Connection, Master
from cli_support import one_error_line, refused

NS = ssp.NS
TIMING = ("wall_time_s", "real_time_factor")


def q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    from fmu_support import prebuilt_fmu_dir

    return prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("ssprun") / "fmus")


def invoke(*args):
    res = CliRunner().invoke(cli.main, [str(a) for a in args], catch_exceptions=True)
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return res.exit_code, res.output


def roundtrip(tmp_path, fmu_dir, scenario_arg, run=None):
    """(run's outputs folder, run-ssp's outputs folder, their exit codes); ``run``: the
    (exit code, output, folder) of a ``run`` of the scenario already made."""
    if run is None:
        code_run, out = invoke("run", scenario_arg, "--out", tmp_path / "run", "--fmus",
                               fmu_dir, "--quiet")
        run_dir = tmp_path / "run"
    else:
        code_run, out, run_dir = run
    code_exp, out2 = invoke("export-ssp", scenario_arg, "--out", tmp_path / "s.ssp",
                            "--fmus", fmu_dir)
    assert code_exp == 0, out2
    code_ssp, out3 = invoke("run-ssp", tmp_path / "s.ssp", "--out", tmp_path / "ssp",
                            "--quiet")
    return run_dir, tmp_path / "ssp", code_run, code_ssp, out3


def same_summary(a: Path, b: Path) -> dict:
    sa = json.loads((a / "summary.json").read_text())
    sb = json.loads((b / "summary.json").read_text())
    assert {k: v for k, v in sa.items() if k not in TIMING} == \
        {k: v for k, v in sb.items() if k not in TIMING}
    return sa


def test_an_exported_ssp_runs_to_the_same_results_as_run(fmu_dir, tmp_path, fig2_cli_run):
    # the `run fig2` half: the session's run (conftest), as test_api compares with too
    run_dir, ssp_dir, code_run, code_ssp, out = roundtrip(tmp_path, fmu_dir, "fig2",
                                                          run=fig2_cli_run)
    assert code_run == code_ssp == 0, out
    assert (ssp_dir / "results.csv").read_bytes() == (run_dir / "results.csv").read_bytes()
    summary = same_summary(run_dir, ssp_dir)
    assert summary["rendezvous"] is True and summary["time_s"] == 229.1125
    # the printed summary in run's format: no error is "none", as run prints it
    assert "  error                       none" in out.splitlines()
    assert (ssp_dir / "trajectory.png").stat().st_size > 0
    assert (ssp_dir / "controls.png").stat().st_size > 0


def test_an_exported_6dof_ssp_round_trips_too(fmu_dir, tmp_path):
    """The 6-DOF aircraft get their trim wind as bound input start values."""
    text = (scenario.SCENARIO_DIR / "fig2.toml").read_text()
    text = text.replace('plant = "point-mass"', 'plant = "jsbsim"') \
        .replace("stop_time_s = 2000.0", "stop_time_s = 5.0")
    (tmp_path / "six.toml").write_text(text)
    run_dir, ssp_dir, code_run, code_ssp, out = roundtrip(tmp_path, fmu_dir,
                                                          tmp_path / "six.toml")
    assert code_run == code_ssp == 1, out       # 5 s: no rendezvous yet
    rows = (ssp_dir / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 401 and "receiver_altitude_ft" in rows[0]
    assert (ssp_dir / "results.csv").read_bytes() == (run_dir / "results.csv").read_bytes()
    assert same_summary(run_dir, ssp_dir)["plant"] == "jsbsim"


# --- a system of other components --------------------------------------------------------
def plain_system(fmu_dir):
    """A point mass flying a flight plan in a wind field: no rendezvous components."""
    case = scenario.load("fig2").case
    comps = [Component("plan", fmu_dir / "FlightPlan.fmu",
                       system.flight_plan_parameters(case.flight_plan)),
             Component("uav", fmu_dir / "PointMassAircraft.fmu",
                       system.aircraft_parameters(case.tanker)),
             Component("air", fmu_dir / "WindField.fmu", system.wind_parameters(case.wind))]
    conns = [Connection("plan.heading_rate_cmd", "uav.heading_rate_cmd"),
             Connection("plan.acceleration_cmd", "uav.acceleration_cmd"),
             Connection("uav.north", "air.north"), Connection("uav.east", "air.east"),
             Connection("air.wind_north", "uav.wind_north"),
             Connection("air.wind_east", "uav.wind_east")]
    return dataclasses.replace(case, stop_time=40.0), comps, conns


def test_a_system_without_the_rendezvous_components_runs_to_its_stop_time(fmu_dir,
                                                                          tmp_path):
    case, comps, conns = plain_system(fmu_dir)
    path = ssp.export_ssp(case, fmu_dir, tmp_path / "plain.ssp", components=comps,
                          connections=conns)
    code, out = invoke("run-ssp", path, "--out", tmp_path / "o", "--quiet")
    assert code == 0, out
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["steps"] == 3200 and summary["error"] is None
    header, *rows = (tmp_path / "o" / "results.csv").read_text().splitlines()
    names = [h.strip('"') for h in header.split(",")]
    assert names[0] == "time" and "uav.north" in names and "air.wind_north" in names
    assert len(rows) == 3201
    with Master(comps, conns, step=case.step) as m:      # the same system, by hand
        ref = m.run(40.0, record=["uav.north", "uav.heading"])
    last = dict(zip(names, rows[-1].split(",")))
    assert float(last["uav.north"]) == ref.columns["uav.north"][-1]
    assert float(last["uav.heading"]) == ref.columns["uav.heading"][-1]


# --- parameter bindings ----------------------------------------------------------------
@pytest.fixture(scope="module")
def exported(fmu_dir, tmp_path_factory) -> Path:
    case = scenario.load("fig2").case
    return ssp.export_ssp(case, fmu_dir, tmp_path_factory.mktemp("exp") / "fig2.ssp")


def edited(src: Path, dst: Path, edit=None, files: dict | None = None, drop=()) -> Path:
    """A copy of the SSP ``src`` with its SSD edited by ``edit(root)`` and ``files``
    replaced or added."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if info.filename in drop or info.filename in (files or {}):
                continue
            data = zin.read(info)
            if info.filename == "SystemStructure.ssd" and edit is not None:
                root = ET.fromstring(data)
                edit(root)
                data = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
            zout.writestr(info, data)
        for name, data in (files or {}).items():
            zout.writestr(name, data)
    return dst


def component(root, name):
    return next(c for c in root.iter(q("ssd", "Component")) if c.get("name") == name)


def inline_binding(parent, params, prefix=None, units=None):
    """An ssd:ParameterBinding with an inline ssv:ParameterSet of
    [(name, type, value, unit)]."""
    bindings = parent.find(q("ssd", "ParameterBindings"))
    if bindings is None:
        bindings = ET.Element(q("ssd", "ParameterBindings"))
        # schema order in ssd:System: Connectors?, ElementGeometry?, ParameterBindings?, Elements?
        index = 0 if parent.tag == q("ssd", "System") else len(parent)
        parent.insert(index, bindings)
    b = ET.SubElement(bindings, q("ssd", "ParameterBinding"))
    if prefix is not None:
        b.set("prefix", prefix)
    values = ET.SubElement(b, q("ssd", "ParameterValues"))
    pset = ET.SubElement(values, q("ssv", "ParameterSet"), version="1.0", name="inline")
    ps = ET.SubElement(pset, q("ssv", "Parameters"))
    for name, kind, value, unit in params:
        p = ET.SubElement(ps, q("ssv", "Parameter"), name=name)
        t = ET.SubElement(p, q("ssv", kind), value=value)
        if unit:
            t.set("unit", unit)
    if units:
        us = ET.SubElement(pset, q("ssv", "Units"))
        for uname, base in units.items():
            u = ET.SubElement(us, q("ssc", "Unit"), name=uname)
            ET.SubElement(u, q("ssc", "BaseUnit"), base)
    return b


def read(path, tmp_path):
    work = tmp_path / "work"
    work.mkdir(exist_ok=True)
    return ssp_run.read_ssp(path, work)


def test_the_exported_parameters_are_read_exactly(exported, tmp_path):
    got = {c.name: c.parameters for c in read(exported, tmp_path).components}
    case = scenario.load("fig2").case
    want = {c.name: c.parameters for c in system.components(case, Path("fmus"))}
    assert got == want
    assert [list(p) for p in got.values()] == [list(p) for p in want.values()]


def test_bindings_follow_the_standard(exported, tmp_path):
    def edit(root):
        rec = component(root, "receiver")
        # a later component binding wins over the exported one; ft converted to m
        inline_binding(rec, [("initial_north", "Real", "1000.0", "ft"),
                             ("turn_rate_tau", "Real", "0.5", None),
                             ("no_such_parameter", "Real", "1.0", None)],
                       units={"ft": {"m": "1", "factor": "0.3048"}})
        # the system's binding (prefix: the element) wins over the components'
        sys_elem = root.find(q("ssd", "System"))
        inline_binding(sys_elem, [("turn_rate_tau", "Real", "0.25", None),
                                  ("accel_tau", "Real", "2.0", "s")], prefix="receiver.")
        inline_binding(sys_elem, [("tanker.initial_east", "Real", "5.0", None),
                                  ("nobody.x", "Real", "1.0", None)])
    path = edited(exported, tmp_path / "b.ssp", edit)
    s = read(path, tmp_path)
    comps = {c.name: c.parameters for c in s.components}
    assert comps["receiver"]["initial_north"] == pytest.approx(304.8, abs=1e-12)
    assert comps["receiver"]["turn_rate_tau"] == 0.25
    assert comps["receiver"]["accel_tau"] == 2.0
    assert comps["tanker"]["initial_east"] == 5.0
    assert sorted(s.ignored) == ["nobody.x", "receiver.no_such_parameter"]


BAD = [
    # (what, how to make it, words of the message)
    ("no step", dict(edit=lambda r: r.find(q("ssd", "DefaultExperiment")).remove(
        r.find(q("ssd", "DefaultExperiment")).find(q("ssd", "Annotations")))),
     ["no communication step", "--step"]),
    ("start time", dict(edit=lambda r: r.find(q("ssd", "DefaultExperiment")).set(
        "startTime", "1.0")), ["startTime = 1.0", "not supported"]),
    ("no stop time", dict(edit=lambda r: r.find(q("ssd", "DefaultExperiment")).attrib.pop(
        "stopTime")), ["no stopTime", "--stop-time"]),
    ("version", dict(edit=lambda r: r.set("version", "2.0")), ["SSP version '2.0'"]),
    ("schema", dict(edit=lambda r: ET.SubElement(r.find(q("ssd", "System")),
                                                 q("ssd", "Bogus"))),
     ["not valid SSP 1.0", "ssd:Bogus", "line"]),
    ("nested system", dict(edit=lambda r: ET.SubElement(
        r.find(q("ssd", "System")).find(q("ssd", "Elements")), q("ssd", "System"),
        name="inner")), ["ssd:System 'inner' is not supported", "only FMU components"]),
    ("ssp component", dict(edit=lambda r: component(r, "tanker").set(
        "type", "application/x-ssp-package")),
     ["ssd:Component 'tanker' is not supported", "application/x-ssp-package"]),
    ("model exchange", dict(edit=lambda r: component(r, "tanker").set(
        "implementation", "ModelExchange")),
     ["ssd:Component 'tanker' is not supported", "ModelExchange"]),
    ("source outside", dict(edit=lambda r: component(r, "guidance").set(
        "source", "proxyfmu://localhost?file=resources/RendezvousGuidance.fmu")),
     ["ssd:Component 'guidance'", "outside the archive"]),
    ("source missing", dict(edit=lambda r: component(r, "guidance").set(
        "source", "resources/Nothing.fmu")), ["'resources/Nothing.fmu' is not in the archive"]),
    ("system connectors", dict(edit=lambda r: _system_connector(r)),
     ["ssd:Connectors is not supported", "system connectors"]),
    ("transformation", dict(edit=lambda r: ET.SubElement(
        r.find(q("ssd", "System")).find(q("ssd", "Connections"))[0],
        q("ssc", "LinearTransformation"), factor="2.0")),
     ["ssd:Connection receiver.north -> guidance.receiver_north is not supported",
      "ssc:LinearTransformation"]),
    ("system connection end", dict(edit=lambda r: r.find(q("ssd", "System")).find(
        q("ssd", "Connections"))[0].attrib.pop("startElement")),
     ["(system).north", "system connector"]),
    ("parameter mapping", dict(edit=lambda r: ET.SubElement(
        component(r, "receiver").find(q("ssd", "ParameterBindings"))[0],
        q("ssd", "ParameterMapping"))),
     ["ssd:ParameterMapping is not supported", "parameter mappings"]),
    ("binding type", dict(edit=lambda r: component(r, "receiver").find(
        q("ssd", "ParameterBindings"))[0].set("type", "application/x-cdf")),
     ["ssd:ParameterBinding is not supported", "application/x-cdf"]),
    ("binding to an output", dict(edit=lambda r: inline_binding(
        component(r, "receiver"), [("north", "Real", "1.0", None)])),
     ["parameter 'north'", "causality output", "only parameters and inputs"]),
    ("enumeration value", dict(edit=lambda r: inline_binding(
        component(r, "receiver"), [("accel_tau", "Enumeration", "a", None)])),
     ["ssv:Enumeration is not supported", "parameter 'accel_tau'"]),
    ("type mismatch", dict(edit=lambda r: inline_binding(
        component(r, "receiver"), [("accel_tau", "Integer", "1", None)])),
     ["parameter 'accel_tau'", "ssv:Integer value for a variable of type Real"]),
    ("bad value", dict(edit=lambda r: inline_binding(
        component(r, "receiver"), [("accel_tau", "Real", "fast", None)])),
     ["(inline parameter set): parameter 'accel_tau'", "value 'fast' is not a valid Real"]),
    ("bad value in a parameter file", dict(files={"resources/receiver.ssv": (
        b'<?xml version="1.0"?><ssv:ParameterSet xmlns:ssv="' + NS["ssv"].encode()
        + b'" version="1.0" name="s"><ssv:Parameters><ssv:Parameter name="accel_tau">'
        b'<ssv:Real value="fast"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')}),
     ["bad.ssp:resources/receiver.ssv line 1: not valid SSP 1.0", "'fast'"]),
    ("unit not convertible", dict(edit=lambda r: inline_binding(
        component(r, "receiver"), [("accel_tau", "Real", "1.0", "m")])),
     ["parameter 'accel_tau'", "unit 'm' cannot be converted to the variable's 's'"]),
    ("unit undefined", dict(edit=lambda r: inline_binding(
        component(r, "receiver"), [("accel_tau", "Real", "1.0", "min")])),
     ["unit 'min'", "no unit definition"]),
    ("connection to an unknown variable", dict(edit=lambda r: r.find(
        q("ssd", "System")).find(q("ssd", "Connections"))[0].set("endConnector", "tanker_nrth")),
     ["the system cannot run", "'guidance.tanker_nrth'", "'tanker_north'"]),
    ("parameter file missing", dict(drop=("resources/receiver.ssv",)),
     ["'resources/receiver.ssv' is not in the archive"]),
    ("parameter file not xml", dict(files={"resources/receiver.ssv": b"not xml"}),
     ["bad.ssp:resources/receiver.ssv: not well-formed XML"]),
    ("no ssd", dict(drop=("SystemStructure.ssd",)), ["no SystemStructure.ssd"]),
]


def _system_connector(root):
    sys_elem = root.find(q("ssd", "System"))
    cons = ET.Element(q("ssd", "Connectors"))
    c = ET.SubElement(cons, q("ssd", "Connector"), name="out", kind="output")
    ET.SubElement(c, q("ssc", "Real"))
    sys_elem.insert(0, cons)


def _rename(root, old, new):
    for c in root.iter(q("ssd", "Component")):
        if c.get("name") == old:
            c.set("name", new)
    for con in root.iter(q("ssd", "Connection")):
        for k in ("startElement", "endElement"):
            if con.get(k) == old:
                con.set(k, new)


@pytest.mark.parametrize("what, how, words", BAD, ids=[b[0] for b in BAD])
def test_a_bad_or_unsupported_ssp_exits_2_with_one_line(exported, tmp_path, what, how,
                                                        words):
    path = edited(exported, tmp_path / "bad.ssp", **how)
    code, out = invoke("run-ssp", path, "--out", tmp_path / "o", "--quiet")
    refused(code, out, words)
    assert not (tmp_path / "o" / "results.csv").exists()


def test_a_rendezvous_system_without_the_outputs_of_the_rule_exits_2(exported, tmp_path):
    def edit(root):
        _rename(root, "receiver", "uav")
        _rename(root, "wind_tanker", "receiver")
    path = edited(exported, tmp_path / "r.ssp", edit)
    code, out = invoke("run-ssp", path, "--out", tmp_path / "o", "--quiet")
    assert code == 2, out
    line = one_error_line(out, alone=True)
    assert "component 'receiver' has no output" in line and "rendezvous rule" in line


@pytest.mark.parametrize("content, words", [
    (b"", "not a zip archive"), (b"PK\x05\x06" + b"\0" * 18, "no SystemStructure.ssd")])
def test_a_file_that_is_not_an_ssp_exits_2(tmp_path, content, words):
    (tmp_path / "x.ssp").write_bytes(content)
    code, out = invoke("run-ssp", tmp_path / "x.ssp", "--quiet")
    assert code == 2 and words in one_error_line(out, alone=True)
    code, out = invoke("run-ssp", tmp_path / "missing.ssp", "--quiet")
    assert code == 2 and "no such SSP file" in one_error_line(out, alone=True)


def test_step_and_stop_time_options_override_the_ssp(exported, tmp_path):
    code, out = invoke("run-ssp", exported, "--out", tmp_path / "o", "--quiet",
                       "--stop-time", "2.0", "--step", "0.025")
    assert code == 1, out
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["steps"] == 80 and summary["sim_time_s"] == 2.0
    code, out = invoke("run-ssp", exported, "--quiet", "--step", "-1")
    refused(code, out, ["--step = -1.0 s must be a positive number"])


def test_the_export_validates_against_the_ssp_schema(exported):
    with zipfile.ZipFile(exported) as z:
        ssd = z.read("SystemStructure.ssd")
        ssvs = [z.read(n) for n in z.namelist() if n.endswith(".ssv")]
    schema = ssp_run._schema("SystemStructureDescription.xsd")
    assert schema is not None, "fmpy ships the SSP 1.0 schema"
    from lxml import etree
    assert schema.validate(etree.fromstring(ssd)), schema.error_log.last_error
    sv = ssp_run._schema("SystemStructureParameterValues.xsd")
    assert all(sv.validate(etree.fromstring(x)) for x in ssvs)
    root = ET.fromstring(ssd)
    e = root.find(f"{q('ssd', 'DefaultExperiment')}/{q('ssd', 'Annotations')}/"
                  f"{q('ssc', 'Annotation')}/{q('rdv', 'Experiment')}")
    assert float(e.get("stepSize")) == 0.0125 and float(e.get("rangeMax")) == 30.48


def test_a_scenario_with_its_own_aircraft_fmu_exports_it_through_its_port_map(
        fmu_dir, tmp_path):
    from fmus.build import FmuSpec, build_fmus
    from test_byo_aircraft import HERE, UAV_PORTS, fig2

    (uav,) = build_fmus(tmp_path / "uav", [FmuSpec(
        "ThirdPartyUav", str(HERE / "third_party_aircraft_fmu.py"))])
    data = fig2(receiver={"file": str(uav), "ports": UAV_PORTS})
    case = scenario.parse(data)
    path = ssp.export_ssp(case.case, fmu_dir, tmp_path / "own.ssp")
    s = read(path, tmp_path)
    comps = {c.name: c for c in s.components}
    assert s.descriptions["receiver"].modelName == "ThirdPartyUav"
    assert comps["receiver"].parameters["x0"] == case.case.receiver["north"]
    assert Connection("guidance.heading_rate_cmd", "receiver.psi_dot_cmd") in s.connections
    assert Connection("receiver.pos_n", "guidance.receiver_north") in s.connections
    assert s.connections == system.connections(case.case)


def test_ctrl_c_writes_the_partial_results_and_exits_130(exported, tmp_path):
    from fmu_support import interrupt_once_simulated

    out = tmp_path / "out"
    code, stdout, stderr = interrupt_once_simulated(["run-ssp", exported, "--out", out], 10)
    assert code == 130, stdout + stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"].startswith("interrupted at t = ")
    rows = (out / "results.csv").read_text().splitlines()
    assert summary["sim_time_s"] >= 10.0 and len(rows) - 1 == summary["steps"] + 1


# --- an SSP made to hurt: malformed XML, DTDs and entities, sizes ------------------------
LAUGHS = (b'<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol">'
          + b"".join(b'<!ENTITY lol%d "%s">' % (i, (b"&lol%d;" % (i - 1) if i > 1 else b"&lol;")
                                                 * 10) for i in range(1, 10))
          + b']>\n<lolz>&lol9;</lolz>\n')


def _ssd_with(exported, prolog=b"", edit=None) -> bytes:
    """The exported SSD with ``prolog`` after its XML declaration and ``edit(text)``."""
    with zipfile.ZipFile(exported) as z:
        text = z.read("SystemStructure.ssd")
    head, _, body = text.partition(b"?>")
    text = head + b"?>" + prolog + body
    return edit(text) if edit else text


MALFORMED = [
    # (what, files replaced, words of the message)
    ("not well-formed", {"SystemStructure.ssd": b"<ssd:Sys <<<"},
     ["fig2.ssp:SystemStructure.ssd: not well-formed XML"]),
    ("empty", {"SystemStructure.ssd": b""}, ["SystemStructure.ssd: not well-formed XML"]),
    ("billion laughs", {"SystemStructure.ssd": LAUGHS},
     ["SystemStructure.ssd: has a document type declaration", "DTDs and entities are refused"]),
    ("entity in an attribute", {"SystemStructure.ssd": lambda e: _ssd_with(
        e, edit=lambda t: t.replace(b'name="rendezvous"', b'name="&x;"', 1))},
     ["SystemStructure.ssd: not well-formed XML", "Entity 'x' not defined"]),
    ("entity in an attribute, declared", {"SystemStructure.ssd": lambda e: _ssd_with(
        e, b'\n<!DOCTYPE ssd:SystemStructureDescription [<!ENTITY x "y">]>',
        lambda t: t.replace(b'name="rendezvous"', b'name="&x;"', 1))},
     ["has a document type declaration"]),
    ("external entity", {"SystemStructure.ssd": lambda e: _ssd_with(
        e, b'\n<!DOCTYPE ssd:SystemStructureDescription SYSTEM "file:///etc/passwd">')},
     ["has a document type declaration"]),
    ("a DTD in UTF-16", {"SystemStructure.ssd": lambda e: _ssd_with(
        e, b'\n<!DOCTYPE ssd:SystemStructureDescription [<!ENTITY x "y">]>').decode(
        "utf-8").replace('encoding="UTF-8"', 'encoding="UTF-16"').encode("utf-16")},
     ["has a document type declaration"]),
    ("billion laughs in a parameter file", {"resources/receiver.ssv": LAUGHS},
     ["fig2.ssp:resources/receiver.ssv: has a document type declaration"]),
]


@pytest.mark.parametrize("what, files, words", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_a_malformed_ssd_or_one_with_a_dtd_exits_2_with_one_line(exported, tmp_path, what,
                                                                  files, words):
    files = {k: v(exported) if callable(v) else v for k, v in files.items()}
    path = edited(exported, tmp_path / "fig2.ssp", files=files)
    code, out = invoke("run-ssp", path, "--out", tmp_path / "o", "--quiet")
    refused(code, out, words)
    assert not (tmp_path / "o").exists()


def test_a_component_whose_model_description_has_a_dtd_exits_2(exported, tmp_path):
    with zipfile.ZipFile(exported) as z:
        fmu = z.read("resources/WindField.fmu")
    src = tmp_path / "w.fmu"
    src.write_bytes(fmu)
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                data = LAUGHS
            zout.writestr(info, data)
    path = edited(exported, tmp_path / "fig2.ssp",
                  files={"resources/WindField.fmu": bad.read_bytes()})
    code, out = invoke("run-ssp", path, "--out", tmp_path / "o", "--quiet")
    assert code == 2, out
    assert "fig2.ssp:resources/WindField.fmu:modelDescription.xml: has a document type " \
        "declaration" in one_error_line(out, alone=True)


def raw_zip(path: Path, members) -> Path:
    """A zip archive written byte by byte, so that its headers may lie: ``members`` is
    [(name, raw deflate data, CRC-32, unpacked size the headers declare)]."""
    import struct

    out, central = bytearray(), bytearray()
    for name, data, crc, size in members:
        n = name.encode()
        offset = len(out)
        out += struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0x21, crc, len(data),
                           size, len(n), 0) + n + data
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 0x21, crc,
                               len(data), size, len(n), 0, 0, 0, 0, 0, offset) + n
    out += central + struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(members), len(members),
                                 len(central), len(out), 0)
    path.write_bytes(bytes(out))
    return path


def deflated(data: bytes):
    """(raw deflate data, CRC-32, size) of ``data``."""
    import zlib

    c = zlib.compressobj(6, zlib.DEFLATED, -15)
    return c.compress(data) + c.flush(), zlib.crc32(data), len(data)


@pytest.fixture(scope="module")
def zeros_1_5_gib():
    """(raw deflate data, CRC-32, size) of 1.5 GiB of zero bytes: 1.6 MB, made in
    0.5 s from one flushed 1 MiB block repeated."""
    import zlib

    mib = bytes(1 << 20)
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = c.compress(mib) + c.flush(zlib.Z_FULL_FLUSH)
    crc = 0
    for _ in range(1536):
        crc = zlib.crc32(mib, crc)
    return block * 1536 + c.flush(), crc, 1536 << 20


def ssp_members(exported, replace=None, add=()):
    """The exported SSP's members as raw_zip takes them, with ``replace``d ones."""
    with zipfile.ZipFile(exported) as z:
        members = [(i.filename, *deflated(z.read(i))) for i in z.infolist()]
    members = [(n, *(replace or {}).get(n, rest)) for n, *rest in members]
    return members + list(add)


def refused_quickly(path, tmp_path, words):
    """run-ssp of ``path``: exit 2 with one line holding ``words``, within 5 s; in
    read_ssp's working folder only the good FMUs extracted before (no WindField.fmu,
    the member made bad)."""
    import time

    t0 = time.perf_counter()
    code, out = invoke("run-ssp", path, "--out", tmp_path / "o", "--quiet")
    assert time.perf_counter() - t0 < 5.0
    line = refused(code, out, words)
    work = tmp_path / "work"
    work.mkdir(exist_ok=True)
    with pytest.raises(ssp_run.SspError):
        ssp_run.read_ssp(path, work)
    left = list(work.iterdir())
    assert not [f for f in left if "WindField" in f.name]
    assert sum(f.stat().st_size for f in left) < 1_000_000
    return line


def test_a_member_that_unpacks_to_1_5_gib_is_refused_before_it_is_read(
        exported, tmp_path, zeros_1_5_gib):
    path = raw_zip(tmp_path / "bomb.ssp", ssp_members(
        exported, {"resources/WindField.fmu": zeros_1_5_gib}))
    assert path.stat().st_size < 2_500_000
    refused_quickly(path, tmp_path, [
        "bomb.ssp: member resources/WindField.fmu unpacks to 1,610,612,736 bytes, more than "
        "the 536,870,912 bytes allowed for one member"])


def test_a_member_whose_header_understates_its_size_is_cut_at_the_declared_size(
        exported, tmp_path, zeros_1_5_gib):
    data, crc, _ = zeros_1_5_gib
    path = raw_zip(tmp_path / "liar.ssp", ssp_members(
        exported, {"resources/WindField.fmu": (data, crc, 200_000)}))
    refused_quickly(path, tmp_path, ["liar.ssp: resources/WindField.fmu cannot be unpacked",
                                     "CRC"])


def test_an_archive_over_the_count_or_total_size_limits_is_refused(exported, tmp_path):
    empty = deflated(b"")
    many = raw_zip(tmp_path / "many.ssp", ssp_members(
        exported, add=[(f"resources/x{i}.txt", *empty) for i in range(1000)]))
    refused_quickly(many, tmp_path, ["many.ssp: 1,011 members, more than the 1,000 allowed"])
    data, crc, _ = deflated(b"x")
    big = raw_zip(tmp_path / "big.ssp", ssp_members(
        exported, add=[(f"resources/x{i}.bin", data, crc, 400 << 20) for i in range(3)]))
    refused_quickly(big, tmp_path, ["big.ssp: its members unpack to", "more than the "
                                    "1,073,741,824 bytes allowed"])
    ssd = raw_zip(tmp_path / "ssd.ssp", ssp_members(
        exported, {"SystemStructure.ssd": (data, crc, 20 << 20)}))
    refused_quickly(ssd, tmp_path, ["ssd.ssp: SystemStructure.ssd unpacks to 20,971,520 "
                                    "bytes, more than the 16,777,216 bytes allowed"])


def test_a_component_fmu_over_the_limits_is_refused(exported, tmp_path):
    data, crc, _ = deflated(b"x")
    fmu = raw_zip(tmp_path / "fmu.fmu", [(f"resources/x{i}.bin", data, crc, 300 << 20)
                                         for i in range(4)])
    path = raw_zip(tmp_path / "f.ssp", ssp_members(
        exported, {"resources/WindField.fmu": deflated(fmu.read_bytes())}))
    refused_quickly(path, tmp_path, ["f.ssp:resources/WindField.fmu: its members unpack to "
                                     "1,258,291,200 bytes"])


@pytest.mark.parametrize("attr, value, words", [
    ("stepSize", "fast", "stepSize = 'fast' must be a number > 0"),
    ("rangeMax", "-1", "rangeMax = '-1' must be a number > 0"),
    ("holdTime", "nan", "holdTime = 'nan' must be a number >= 0"),
])
def test_a_bad_number_in_the_experiment_annotation_exits_2(exported, tmp_path, attr, value,
                                                           words):
    def edit(root):
        root.find(f"{q('ssd', 'DefaultExperiment')}/{q('ssd', 'Annotations')}/"
                  f"{q('ssc', 'Annotation')}/{q('rdv', 'Experiment')}").set(attr, value)
    path = edited(exported, tmp_path / "a.ssp", edit)
    code, out = invoke("run-ssp", path, "--out", tmp_path / "o", "--quiet")
    assert code == 2, out
    assert words in one_error_line(out, alone=True)


def test_a_unit_with_factor_0_exits_2(exported, tmp_path):
    path = edited(exported, tmp_path / "u.ssp", lambda r: inline_binding(
        component(r, "receiver"), [("initial_north", "Real", "1.0", "ft")],
        units={"ft": {"m": "1", "factor": "0"}, "m": {"m": "1", "factor": "0"}}))
    code, out = invoke("run-ssp", path, "--out", tmp_path / "o", "--quiet")
    assert code == 2, out
    assert "unit 'ft' has factor = 0.0" in one_error_line(out, alone=True)


def test_a_full_disk_while_unpacking_exits_3_with_one_line(exported, tmp_path, monkeypatch):
    import errno

    from cosim.interop import archive

    def full(path, mode="r", *a, **kw):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(archive, "open", full, raising=False)
    code, out = invoke("run-ssp", exported, "--out", tmp_path / "o", "--quiet")
    assert code == 3, out
    line = one_error_line(out, alone=True)
    assert "could not unpack fig2.ssp's FMUs into the temporary folder" in line
    assert "No space left on device; free some space or set TMPDIR" in line
