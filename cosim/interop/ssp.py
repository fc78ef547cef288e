"""SSP 1.0 export of a scenario's system: the FMUs, their wiring and parameter values.

``export_ssp(case, fmu_dir, out)`` writes one ``.ssp`` archive (a zip):

* ``SystemStructure.ssd``: one system with a component per FMU instance, the
  connectors of every component (inputs, outputs and the parameters the scenario
  sets, each typed, Reals with their unit), the connections, the unit definitions
  and a default experiment (0 to the scenario's stop time; its annotation
  :data:`EXPERIMENT_ANNOTATION` holds the step and the rendezvous rule);
* ``resources/<Model>.fmu``: each FMU once, shared by the instances of it;
* ``resources/<instance>.ssv``: one SSV parameter set per component, referenced from
  the component's ``ParameterBindings``, holding the scenario's values (exact
  ``repr`` of every double) with units.

The instances, parameters and connections come from :func:`cosim.system.components`
and :func:`cosim.system.connections`: the wiring is defined once, there.  Every
parameter set carries the same name, :data:`PARAMETER_SET` ("scenario"): a tool
that selects parameter sets by name (Ecos: ``--parameterSet scenario``) applies all
of them at once.

The XML uses the prefixes ``ssd``, ``ssc`` and ``ssv`` of the SSP standard's
examples, which some importers (Ecos) expect literally.
"""

from __future__ import annotations

import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

from fmus.fmi3_description import TYPES as FMI3_TYPES

from ..master import Connection
from ..case import Case

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "rdv": "urn:rendezvous-fmi:ssp",
}
#: Type of the DefaultExperiment annotation that carries what SSP 1.0 has no place for:
#: the communication step and the rendezvous rule (``rdv:Experiment``, SI attributes
#: ``stepSize`` s, ``closureRate`` m/s, ``holdTime`` s, ``rangeMax`` m); ``rendezvous
#: run-ssp`` reads it, other tools ignore it.
EXPERIMENT_ANNOTATION = "org.rendezvous-fmi.experiment"
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

#: Name of every parameter set in an exported SSP.
PARAMETER_SET = "scenario"
#: Name of the (single) system in an exported SSP.
SYSTEM_NAME = "rendezvous"
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")
_FMI_TYPES = ("Real", "Integer", "Boolean", "String")
#: The SSP 1.0 type of an FMI 3.0 variable element (SSP 1.0 names FMI 2.0's types): the
#: build's FMI 2.0 -> FMI 3.0 type table read backwards.
_FMI3_TYPES = {**{fmi3: fmi2 for fmi2, fmi3 in FMI3_TYPES.items()}, "String": "String"}


class SspError(ValueError):
    """The system cannot be written as SSP (unknown variable, missing FMU)."""


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


class _FmuInterface:
    """What an SSD needs of one FMU: its variables (type, unit, causality) and the
    base units of its unit definitions, read from its model description."""

    def __init__(self, path: Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise SspError(f"FMU {self.path} not found (build it with 'rendezvous build')")
        with zipfile.ZipFile(self.path) as zf:
            root = ET.fromstring(zf.read("modelDescription.xml"))
        self.fmi_version = root.get("fmiVersion")
        self.units: dict[str, dict[str, str]] = {}
        for unit in root.iterfind("UnitDefinitions/Unit"):
            base = unit.find("BaseUnit")
            self.units[unit.get("name")] = dict(base.attrib) if base is not None else {}
        self.variables: dict[str, tuple[str, str, str | None]] = {}   # name -> (causality, type, unit)
        self.order: list[str] = []
        if self.fmi_version == "3.0":    # <Float64 name=... unit=...> and the like
            typed = [(v, _FMI3_TYPES[v.tag], v) for v in root.iterfind("ModelVariables/*")
                     if v.tag in _FMI3_TYPES]
        else:                           # <ScalarVariable name=...><Real unit=.../>
            typed = [(sv, t.tag, t) for sv in root.iterfind("ModelVariables/ScalarVariable")
                     for t in sv if t.tag in _FMI_TYPES]
        for var, fmi_type, type_elem in typed:
            self.variables[var.get("name")] = (var.get("causality", "local"), fmi_type,
                                               type_elem.get("unit"))
            self.order.append(var.get("name"))

    def variable(self, instance: str, name: str):
        if name not in self.variables:
            raise SspError(f"'{instance}.{name}': {self.path.name} has no variable {name!r}")
        return self.variables[name]


def _format(value, fmi_type: str) -> str:
    if fmi_type == "Real":
        return repr(float(value))
    if fmi_type == "Integer":
        return str(int(value))
    if fmi_type == "Boolean":
        return "true" if value else "false"
    return str(value)


def _typed(parent: ET.Element, prefix: str, fmi_type: str, unit: str | None, **attrib):
    elem = ET.SubElement(parent, _q(prefix, fmi_type), attrib)
    if fmi_type == "Real" and unit:
        elem.set("unit", unit)
    return elem


def _units_element(parent: ET.Element, prefix_tag: str, units: dict[str, dict]) -> None:
    if not units:
        return
    node = ET.SubElement(parent, prefix_tag)
    for name in sorted(units):
        u = ET.SubElement(node, _q("ssc", "Unit"), name=name)
        base = {k: v for k, v in units[name].items() if k in _BASE_UNITS}
        ET.SubElement(u, _q("ssc", "BaseUnit"), base)


def parameter_set_xml(parameters: dict, interface: _FmuInterface, instance: str) -> bytes:
    """The SSV document of one component's parameter values."""
    root = ET.Element(_q("ssv", "ParameterSet"), version="1.0", name=PARAMETER_SET)
    params = ET.SubElement(root, _q("ssv", "Parameters"))
    used = {}
    for name, value in parameters.items():
        causality, fmi_type, unit = interface.variable(instance, name)
        if causality not in ("parameter", "input"):
            raise SspError(f"'{instance}.{name}' has causality {causality}: not a parameter")
        p = ET.SubElement(params, _q("ssv", "Parameter"), name=name)
        _typed(p, "ssv", fmi_type, unit, value=_format(value, fmi_type))
        if fmi_type == "Real" and unit:
            used[unit] = interface.units.get(unit, {})
    _units_element(root, _q("ssv", "Units"), used)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def system_structure(case: Case, fmu_dir: Path, *, name: str | None = None,
                     sources: dict[str, str] | None = None,
                     components=None, connections=None,
                     fmi: int = 2) -> tuple[bytes, dict[str, bytes | Path]]:
    """(SystemStructure.ssd, {archive path: bytes or FMU file}) for ``case``, on the
    FMI ``fmi`` (2 or 3) builds of the FMUs in ``fmu_dir``.

    ``sources`` maps instance names to a component ``source`` other than the
    bundled ``resources/<Model>.fmu`` (e.g. Ecos's ``proxyfmu://localhost?file=...``
    to run that instance in a separate process)."""
    from .. import system

    comps = list(components if components is not None
                 else system.components(case, fmu_dir, fmi=fmi))
    conns: list[Connection] = list(connections if connections is not None
                                   else system.connections(case))
    interfaces: dict[Path, _FmuInterface] = {}
    files: dict[str, bytes | Path] = {}
    per_instance: dict[str, _FmuInterface] = {}
    for c in comps:
        path = Path(c.fmu).resolve()
        if path not in interfaces:
            interfaces[path] = _FmuInterface(path)
            files[f"resources/{path.name}"] = path
        per_instance[c.name] = interfaces[path]

    # connectors: the parameters the scenario sets, then every input and output
    connected = {}
    for con in conns:
        for ref in (con.source, con.target):
            inst, var = ref.split(".", 1)
            if inst not in per_instance:
                raise SspError(f"connection end '{ref}': unknown instance {inst!r}")
            per_instance[inst].variable(inst, var)
            connected.setdefault(inst, set()).add(var)

    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0",
                      name=name or case.name, generationTool="rendezvous-fmi (cosim.interop.ssp)")
    sys_elem = ET.SubElement(root, _q("ssd", "System"), name=SYSTEM_NAME,
                             description="receiver, tanker, their wind fields, the tanker's "
                                         "flight plan and the rendezvous guidance")
    elements = ET.SubElement(sys_elem, _q("ssd", "Elements"))
    units_used: dict[str, dict] = {}
    for c in comps:
        iface = per_instance[c.name]
        source = (sources or {}).get(c.name, f"resources/{Path(c.fmu).name}")
        comp = ET.SubElement(elements, _q("ssd", "Component"), name=c.name,
                             type="application/x-fmu-sharedlibrary", source=source)
        connectors = ET.SubElement(comp, _q("ssd", "Connectors"))
        names = [n for n in c.parameters] + [
            n for n in iface.order if iface.variables[n][0] in ("input", "output")]
        for var in names:
            causality, fmi_type, unit = iface.variable(c.name, var)
            kind = causality if causality in ("input", "output") else "parameter"
            conn = ET.SubElement(connectors, _q("ssd", "Connector"), name=var, kind=kind)
            _typed(conn, "ssc", fmi_type, unit)
            if fmi_type == "Real" and unit:
                units_used[unit] = iface.units.get(unit, {})
        if c.parameters:
            bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            ssv_path = f"resources/{c.name}.ssv"
            ET.SubElement(bindings, _q("ssd", "ParameterBinding"),
                          type="application/x-ssp-parameter-set", source=ssv_path)
            files[ssv_path] = parameter_set_xml(c.parameters, iface, c.name)
    if conns:
        cons = ET.SubElement(sys_elem, _q("ssd", "Connections"))
        for con in conns:
            (si, sv), (ti, tv) = con.source.split(".", 1), con.target.split(".", 1)
            ET.SubElement(cons, _q("ssd", "Connection"), startElement=si, startConnector=sv,
                          endElement=ti, endConnector=tv)
    _units_element(root, _q("ssd", "Units"), units_used)
    experiment = ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime="0.0",
                               stopTime=repr(float(case.stop_time)))
    note = ET.SubElement(ET.SubElement(experiment, _q("ssd", "Annotations")),
                         _q("ssc", "Annotation"), type=EXPERIMENT_ANNOTATION)
    ET.SubElement(note, _q("rdv", "Experiment"), stepSize=repr(float(case.step)),
                  closureRate=repr(float(case.closure_threshold)),
                  holdTime=repr(float(case.hold_time)), rangeMax=repr(float(case.range_max)))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n", files


def connector_types(ssp_path: str | Path) -> dict[str, str]:
    """``instance.connector`` -> type name (Real, Integer, ...) of an SSP's
    top-level system, read from its SystemStructure.ssd (within the limits of
    :mod:`cosim.interop.archive`, DTDs and entities refused: ValueError)."""
    from . import archive

    where = Path(ssp_path).name
    with zipfile.ZipFile(ssp_path) as zf:
        archive.check_directory(zf, where, ValueError)
        data = archive.read_member(zf, "SystemStructure.ssd", archive.MAX_XML_BYTES, where,
                                   ValueError)
    archive.parse_xml(data, f"{where}:SystemStructure.ssd", ValueError)
    root = ET.fromstring(data)
    types = {}
    for comp in root.iterfind(f"{_q('ssd', 'System')}/{_q('ssd', 'Elements')}/"
                              f"{_q('ssd', 'Component')}"):
        for conn in comp.iterfind(f"{_q('ssd', 'Connectors')}/{_q('ssd', 'Connector')}"):
            kind = next((c.tag.split('}')[1] for c in conn if c.tag.startswith(f"{{{NS['ssc']}}}")),
                        None)
            types[f"{comp.get('name')}.{conn.get('name')}"] = kind
    return types


def export_ssp(case: Case, fmu_dir: Path, out: Path, **kw) -> Path:
    """Write the SSP archive of ``case``'s system to ``out``; returns ``out``.

    The archive is written next to ``out`` first and moved into place, so a failed
    export leaves no partial file.  Keyword arguments go to :func:`system_structure`."""
    import os

    out = Path(out)
    ssd, files = system_structure(case, fmu_dir, **kw)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.name}.partial")
    try:
        with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", ssd)
            for arcname in sorted(files):
                data = files[arcname]
                if isinstance(data, Path):
                    zf.write(data, arcname)
                else:
                    zf.writestr(arcname, data)
        os.replace(partial, out)
    finally:
        if partial.exists():
            partial.unlink()
    return out
