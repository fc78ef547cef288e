"""SSP 1.0 in: read an SSP archive's system and run it on this project's master.

:func:`read_ssp` reads ``SystemStructure.ssd`` (checked against the SSP 1.0 schema
that fmpy ships), takes one FMU component per element, applies the parameter
bindings as the standard says, and returns the components, connections and default
experiment as :class:`cosim.master.Component` and :class:`cosim.master.Connection`.
:func:`run_ssp` runs them on :class:`cosim.master.Master` (Jacobi coupling, fixed
step), with the note's rendezvous rule as stop condition when the system has
``guidance``, ``receiver`` and ``tanker`` components (through
:func:`cosim.system.run`, as ``rendezvous run`` does), else to the stop time.

Parameter bindings (SSP 1.0, ``ssd:ParameterBinding``): SSV parameter sets, in a
file of the archive (``source``, relative to the SSD or, with
``sourceBase="component"``, inside the component's FMU) or inline
(``ssd:ParameterValues``); on a component, names are the FMU's variable names; on the
system, ``element.variable`` (with the binding's ``prefix`` prepended).  Later
bindings win over earlier ones at the same level, the system's over the components';
a name that matches no variable is ignored (and listed); a Real value in another unit
than the variable's is converted when both units are defined with the same base
units.  Only variables an FMU lets be set before initialization can be bound
(parameters and inputs, not constants).

What this master cannot do is refused with :class:`SspError` naming the element:
nested systems and SSP components, signal dictionaries, system connectors, parameter
mappings, connection transformations, model-exchange components, sources outside the
archive, a start time other than 0.

The archive is someone else's: its directory is checked against the limits of
:mod:`cosim.interop.archive` (member count, sizes) before anything is read, every
member is unpacked with its bytes counted, every XML file (the SSD, parameter files,
the components' model descriptions) is parsed with DTDs and entities refused and
checked against its schema before anything else is read from it.  Whatever is wrong
with the archive is an :class:`SspError`.
"""

from __future__ import annotations

import math
import posixpath
import zipfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from .. import slave
from ..master import MAX_DESCRIPTION_BYTES, Component, Connection
from . import archive
from .ssp import EXPERIMENT_ANNOTATION, NS


class SspError(ValueError):
    """The SSP is invalid or uses what this master does not support; the message names
    the file and the element."""


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _prefixed(tag: str) -> str:
    """``ssd:Component`` for the element's tag, with the standard's prefixes."""
    uri, _, name = tag[1:].partition("}") if tag.startswith("{") else ("", "", tag)
    prefix = next((p for p, u in NS.items() if u == uri), None)
    return f"{prefix}:{name}" if prefix else name


FMU_TYPE = "application/x-fmu-sharedlibrary"
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
_FMI_TYPES = ("Real", "Integer", "Boolean", "String")
#: The SSP 1.0 type (FMI 2.0's name) of each kind of variable the master handles
#: (an FMI 3.0 Float64 is an ssv:Real, an Int32 an ssv:Integer).
_SSP_TYPES = {slave.FLOAT: "Real", slave.INT: "Integer", slave.BOOL: "Boolean",
              slave.STRING: "String"}


def _ssp_type(variable) -> str | None:
    return _SSP_TYPES.get(slave.kind_of(variable))


@dataclass
class SspSystem:
    """What :func:`read_ssp` found: a system this master can run."""

    name: str                                   #: the SSD's name
    system: str                                 #: the system's name
    components: list                            #: cosim.master.Component, FMU paths extracted
    connections: list                           #: cosim.master.Connection
    stop_time: float | None                     #: DefaultExperiment stopTime, s
    step: float | None = None                   #: from the project's annotation, s
    rule: dict = field(default_factory=dict)    #: rendezvous rule from the annotation, SI
    ignored: list = field(default_factory=list)  #: bound names that matched no variable
    descriptions: dict = field(default_factory=dict)  #: instance -> fmpy model description

    @property
    def rendezvous(self) -> bool:
        """The system has the guidance, receiver and tanker components."""
        return {"guidance", "receiver", "tanker"} <= {c.name for c in self.components}


# --- the schema ------------------------------------------------------------------------
def _schema(name: str):
    """The SSP 1.0 XML schema ``name`` that fmpy ships (lxml), or None if absent."""
    import os

    import fmpy
    from lxml import etree

    path = os.path.join(os.path.dirname(fmpy.__file__), "ssp", "schema", name)
    if not os.path.isfile(path):
        return None
    return etree.XMLSchema(etree.parse(path))


def _validate(data: bytes, schema_name: str, where: str, doc=None) -> ET.Element:
    """Parse ``data`` (DTDs and entities refused; ``doc``: its lxml parse, if made
    already) and check it against the schema; SspError with the first problem."""
    if doc is None:
        doc = archive.parse_xml(data, where, SspError)
    schema = _schema(schema_name)
    if schema is not None and not schema.validate(doc):
        err = schema.error_log.last_error
        msg = err.message.replace("{" + NS["ssd"] + "}", "ssd:") \
            .replace("{" + NS["ssc"] + "}", "ssc:").replace("{" + NS["ssv"] + "}", "ssv:")
        raise SspError(f"{where} line {err.line}: not valid SSP 1.0: {msg}")
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:     # what lxml took and expat does not
        raise SspError(f"{where}: not well-formed XML ({exc})") from None


# --- units -----------------------------------------------------------------------------
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _unit_table(parent: ET.Element | None, tag: str) -> dict:
    """unit name -> (base exponents, factor, offset) from a Units element (validated:
    the numbers parse)."""
    out = {}
    units = parent.find(tag) if parent is not None else None
    for u in (units if units is not None else []):
        base = u.find(_q("ssc", "BaseUnit"))
        b = base.attrib if base is not None else {}
        out[u.get("name")] = (tuple(int(b.get(k, 0)) for k in _BASE),
                              float(b.get("factor", 1.0)), float(b.get("offset", 0.0)))
    return out


def _usable(unit: str, definition: tuple, what: str) -> tuple:
    _, factor, offset = definition
    if not (math.isfinite(factor) and factor != 0.0 and math.isfinite(offset)):
        raise SspError(f"{what}: unit '{unit}' has factor = {factor!r} and offset = "
                       f"{offset!r}; a conversion needs a finite factor other than 0 and a "
                       f"finite offset")
    return definition


def _md_units(md) -> dict:
    out = {}
    for u in md.unitDefinitions:
        b = u.baseUnit
        if b is None:
            continue
        out[u.name] = (tuple(int(getattr(b, k, 0) or 0) for k in _BASE),
                       float(getattr(b, "factor", 1.0) or 1.0),
                       float(getattr(b, "offset", 0.0) or 0.0))
    return out


def _unit(v) -> str | None:
    if getattr(v, "unit", None):
        return v.unit
    dt = getattr(v, "declaredType", None)
    return getattr(dt, "unit", None) if dt is not None else None


# --- reading ---------------------------------------------------------------------------
def _member(zf: zipfile.ZipFile, base: str, uri: str, what: str, where: str) -> str:
    """The archive member a relative ``uri`` names (resolved against ``base``)."""
    if not uri:
        raise SspError(f"{where}: {what} has an empty source")
    if ":" in uri.split("/", 1)[0] or uri.startswith("/"):
        raise SspError(f"{where}: {what} source '{uri}' is outside the archive (a URI "
                       f"with a scheme or an absolute path); only files inside the .ssp "
                       f"are supported")
    name = posixpath.normpath(posixpath.join(posixpath.dirname(base), uri))
    if name.startswith("../") or name not in zf.namelist():
        raise SspError(f"{where}: {what} source '{uri}' is not in the archive")
    return name


def _unsupported(elem: ET.Element, where: str, why: str) -> SspError:
    name = elem.get("name")
    label = f"{_prefixed(elem.tag)}" + (f" '{name}'" if name else "")
    return SspError(f"{where}: {label} is not supported: {why}")


def _parameter_set(root: ET.Element, where: str) -> tuple[list, dict]:
    """([(name, type, value text, unit)], units) of an ssv:ParameterSet element."""
    if root.tag != _q("ssv", "ParameterSet"):
        raise SspError(f"{where}: not an SSV parameter set (root element "
                       f"{_prefixed(root.tag)})")
    out = []
    params = root.find(_q("ssv", "Parameters"))
    for p in (params if params is not None else []):
        typed = next((c for c in p if c.tag.startswith("{" + NS["ssv"] + "}")), None)
        kind = _local(typed.tag) if typed is not None else None
        if kind not in _FMI_TYPES:
            raise _unsupported(typed if typed is not None else p, where,
                               f"parameter '{p.get('name')}': only ssv:Real, ssv:Integer, "
                               f"ssv:Boolean and ssv:String values")
        out.append((p.get("name"), kind, typed.get("value"), typed.get("unit")))
    return out, _unit_table(root, _q("ssv", "Units"))


def _bindings(zf, elem: ET.Element, ssd_name: str, where: str, fmu_member: str | None,
              archive_name: str = "", fmu_file: Path | None = None):
    """Every ssd:ParameterBinding of ``elem`` in document order:
    [(prefix, [(name, type, value, unit)], units, source label)]; ``fmu_file``: the
    component's FMU as extracted (read for ``sourceBase="component"``)."""
    out = []
    bindings = elem.find(_q("ssd", "ParameterBindings"))
    for b in (bindings if bindings is not None else []):
        if b.get("type", PARAMETER_SET_TYPE) != PARAMETER_SET_TYPE:
            raise _unsupported(b, where, f"parameter binding of type '{b.get('type')}' "
                                         f"(only {PARAMETER_SET_TYPE})")
        if b.find(_q("ssd", "ParameterMapping")) is not None:
            raise _unsupported(b.find(_q("ssd", "ParameterMapping")), where,
                               "parameter mappings (bind the variables' own names)")
        source = b.get("source")
        if source:
            if b.get("sourceBase", "SSD") == "component":
                if fmu_member is None:
                    raise _unsupported(b, where, "sourceBase='component' on a system")
                label = f"{archive_name}{fmu_member}:{source}"
                with zipfile.ZipFile(fmu_file) as fmu:
                    if source not in fmu.namelist():
                        raise SspError(f"{where}: parameter binding source '{source}' is "
                                       f"not in the component's FMU")
                    data = archive.read_member(fmu, source, archive.MAX_XML_BYTES,
                                               f"{archive_name}{fmu_member}", SspError)
            else:
                member = _member(zf, ssd_name, source, "parameter binding", where)
                label = f"{archive_name}{member}"
                data = archive.read_member(zf, member, archive.MAX_XML_BYTES,
                                           archive_name.rstrip(":"), SspError)
            root = _validate(data, "SystemStructureParameterValues.xsd", label)
        else:
            inline = b.find(_q("ssd", "ParameterValues"))
            sets = [c for c in (inline if inline is not None else [])]
            if len(sets) != 1:
                raise SspError(f"{where}: a parameter binding without source needs one "
                               f"inline ssv:ParameterSet in ssd:ParameterValues")
            root, label = sets[0], f"{where} (inline parameter set)"
        values, units = _parameter_set(root, label)
        out.append((b.get("prefix", ""), values, units, label))
    return out


def _convert(value: float, unit: str | None, target: str | None, tables: list,
             what: str) -> float:
    """``value`` in ``unit`` converted to ``target`` (SSP unit definitions in
    ``tables``, first match wins)."""
    if not unit or not target or unit == target:
        return value
    defs = {}
    for t in tables:
        for k, v in t.items():
            defs.setdefault(k, v)
    if unit not in defs or target not in defs:
        missing = unit if unit not in defs else target
        raise SspError(f"{what}: unit '{unit}' differs from the variable's '{target}' and "
                       f"'{missing}' has no unit definition to convert with")
    (b1, f1, o1), (b2, f2, o2) = (_usable(unit, defs[unit], what),
                                  _usable(target, defs[target], what))
    if b1 != b2:
        raise SspError(f"{what}: unit '{unit}' cannot be converted to the variable's "
                       f"'{target}' (other base units)")
    return (value * f1 + o1 - o2) / f2


def _value(kind: str, text: str | None, variable, what: str):
    if _ssp_type(variable) != kind:
        raise SspError(f"{what}: an ssv:{kind} value for a variable of type {variable.type}")
    try:
        if kind == "Real":
            return float(text)
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise ValueError(text)
            return text in ("true", "1")
        return "" if text is None else text
    except (TypeError, ValueError):
        raise SspError(f"{what}: value {text!r} is not a valid {kind}") from None


def read_ssp(path: str | Path, workdir: str | Path) -> SspSystem:
    """Read the SSP archive ``path``; its FMUs are written into ``workdir``."""
    from fmpy import read_model_description

    path = Path(path)
    where = path.name
    if path.is_dir() or not path.is_file():
        raise SspError(f"{path}: no such SSP file")
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise SspError(f"{path}: not an SSP (not a zip archive)") from None
    except OSError as exc:
        raise SspError(f"{path}: cannot read the SSP file: {exc.strerror or exc}") from None
    with zf:
        archive.check_directory(zf, path.name, SspError)
        ssd_name = "SystemStructure.ssd"
        if ssd_name not in zf.namelist():
            raise SspError(f"{path}: not an SSP (no {ssd_name} at its root)")
        where = f"{path.name}:{ssd_name}"
        raw = archive.read_member(zf, ssd_name, archive.MAX_XML_BYTES, path.name, SspError)
        head = archive.parse_xml(raw, where, SspError)     # DTDs and entities refused
        if head.tag == _q("ssd", "SystemStructureDescription") \
                and head.get("version") not in (None, "1.0"):
            raise SspError(f"{where}: SSP version {head.get('version')!r}: only SSP 1.0 is "
                           f"supported")
        root = _validate(raw, "SystemStructureDescription.xsd", where, head)
        ssd_units = _unit_table(root, _q("ssd", "Units"))
        system = root.find(_q("ssd", "System"))
        sys_where = f"{where}: ssd:System '{system.get('name')}'"
        for child in system:
            tag = _local(child.tag)
            if tag == "Connectors" and len(child):
                raise _unsupported(child, sys_where, "system connectors (this master runs "
                                   "closed systems: connect the components to each other)")
            if tag == "SignalDictionaries" and len(child):
                raise _unsupported(child, sys_where, "signal dictionaries")

        workdir = Path(workdir)
        components, fmu_members, descriptions, unit_tables = [], {}, {}, {}
        elements = system.find(_q("ssd", "Elements"))
        for elem in (elements if elements is not None else []):
            name = elem.get("name")
            if elem.tag != _q("ssd", "Component"):
                raise _unsupported(elem, sys_where, "only FMU components (no nested systems "
                                   "or signal dictionary references)")
            c_where = f"{where}: ssd:Component '{name}'"
            if elem.get("type", FMU_TYPE) != FMU_TYPE:
                raise _unsupported(elem, where, f"component type '{elem.get('type')}' "
                                   f"(only FMUs, {FMU_TYPE})")
            if elem.get("implementation", "any") not in ("any", "CoSimulation"):
                raise _unsupported(elem, where, f"implementation "
                                   f"'{elem.get('implementation')}' (only CoSimulation)")
            member = _member(zf, ssd_name, elem.get("source", ""), "the component", c_where)
            if member not in fmu_members:
                target = workdir / f"{len(fmu_members)}_{posixpath.basename(member)}"
                archive.extract_member(zf, member, target, archive.MAX_MEMBER_BYTES,
                                       path.name, SspError)
                try:
                    _check_fmu(target, f"{path.name}:{member}", c_where, member)
                except SspError:
                    target.unlink()
                    raise
                fmu_members[member] = target
            try:
                md = read_model_description(str(fmu_members[member]))
            except Exception as exc:
                raise SspError(f"{c_where}: {member} is not a valid FMU "
                               f"({' '.join(str(exc).split())})") from None
            if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
                raise _unsupported(elem, where, f"{member} is FMI {md.fmiVersion}"
                                   f"{'' if md.coSimulation else ' model exchange'}; only "
                                   f"FMI 2.0 and 3.0 co-simulation FMUs run on this master")
            descriptions[name] = md
            unit_tables[name] = _md_units(md)
            components.append((name, elem, member))

        # parameter bindings: components' first, then the system's (which win)
        variables = {n: {v.name: v for v in md.modelVariables} for n, md in descriptions.items()}
        values = {n: {} for n in descriptions}
        ignored = []

        def apply(target: str, name: str, kind, text, unit, units, label):
            v = variables[target].get(name)
            what = f"{label}: parameter '{name}'"
            if v is None:
                ignored.append(f"{target}.{name}")
                return
            if v.causality not in ("parameter", "input") or v.variability == "constant":
                raise SspError(f"{what} binds variable '{target}.{name}' of causality "
                               f"{v.causality} and variability {v.variability}; only "
                               f"parameters and inputs can be set")
            value = _value(kind, text, v, what)
            if kind == "Real":
                value = _convert(value, unit, _unit(v), [units, ssd_units, unit_tables[target]],
                                 what)
            values[target][name] = value       # a later binding overrides

        for name, elem, member in components:
            for prefix, params, units, label in _bindings(
                    zf, elem, ssd_name, f"{where}: ssd:Component '{name}'", member,
                    f"{path.name}:", fmu_members[member]):
                for pname, kind, text, unit in params:
                    apply(name, prefix + pname, kind, text, unit, units, label)
        for prefix, params, units, label in _bindings(zf, system, ssd_name, sys_where, None,
                                                      f"{path.name}:"):
            for pname, kind, text, unit in params:
                full = prefix + pname
                inst, _, var = full.partition(".")
                if inst not in variables or not var:
                    ignored.append(full)
                    continue
                apply(inst, var, kind, text, unit, units, label)

    connections = []
    cons = system.find(_q("ssd", "Connections"))
    for con in (cons if cons is not None else []):
        a, b = con.get("startElement"), con.get("endElement")
        label = (f"{where}: ssd:Connection {a or '(system)'}.{con.get('startConnector')} -> "
                 f"{b or '(system)'}.{con.get('endConnector')}")
        if not a or not b:
            raise SspError(f"{label} is not supported: it ends at a system connector")
        for t in con:
            if _local(t.tag) not in ("ConnectionGeometry", "Annotations"):
                raise SspError(f"{label} is not supported: it has a {_prefixed(t.tag)} "
                               f"(connect the variables directly)")
        connections.append(Connection(f"{a}.{con.get('startConnector')}",
                                      f"{b}.{con.get('endConnector')}"))

    start, stop, step, rule = 0.0, None, None, {}
    exp = root.find(_q("ssd", "DefaultExperiment"))
    if exp is not None:
        start = float(exp.get("startTime", 0.0))
        stop = float(exp.get("stopTime")) if exp.get("stopTime") is not None else None
        for ann in exp.iter(_q("ssc", "Annotation")):
            if ann.get("type") == EXPERIMENT_ANNOTATION:
                e = ann.find(_q("rdv", "Experiment"))
                if e is not None:
                    a_where = f"{where}: ssd:DefaultExperiment annotation rdv:Experiment"
                    step = _positive(e, "stepSize", a_where) if e.get("stepSize") else None
                    rule = {k: _positive(e, k, a_where, zero=k == "holdTime")
                            for k in ("closureRate", "holdTime", "rangeMax")
                            if e.get(k) is not None}
    if start != 0.0:
        raise SspError(f"{where}: ssd:DefaultExperiment startTime = {start!r} is not "
                       f"supported: runs start at 0 s")
    comps = [Component(name, fmu_members[member], values[name])
             for name, _, member in components]
    return SspSystem(root.get("name") or system.get("name") or path.stem,
                     system.get("name") or "", comps, connections, stop, step, rule,
                     ignored, descriptions)


def _positive(elem: ET.Element, key: str, where: str, zero: bool = False) -> float:
    """Attribute ``key`` of the project's annotation (not covered by the schema): a
    finite number > 0 (>= 0 with ``zero``)."""
    text = elem.get(key)
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and (value >= 0.0 if zero else value > 0.0)):
        raise SspError(f"{where}: {key} = {text!r} must be a number "
                       f"{'>= 0' if zero else '> 0'}")
    return value


def _check_fmu(fmu: Path, label: str, where: str, member: str) -> None:
    """The component FMU ``fmu`` (extracted from member ``member``) is a zip archive
    within the limits whose modelDescription.xml can be read safely (size, no DTD)."""
    try:
        fz = zipfile.ZipFile(fmu)
    except zipfile.BadZipFile:
        raise SspError(f"{where}: {member} is not a valid FMU (not a zip archive)") from None
    with fz:
        archive.check_directory(fz, label, SspError, max_members=archive.MAX_FMU_MEMBERS)
        if "modelDescription.xml" in fz.namelist():
            data = archive.read_member(fz, "modelDescription.xml", MAX_DESCRIPTION_BYTES,
                                       label, SspError)
            archive.parse_xml(data, f"{label}:modelDescription.xml", SspError)


# --- running ---------------------------------------------------------------------------
#: FMU model name -> the scenario plant it is, for the summary and the recorded columns.
PLANT_OF_MODEL = {"PointMassAircraft": "point-mass", "JSBSimAircraft": "jsbsim"}


def rendezvous_case(ssp: SspSystem, step: float, stop_time: float):
    """A :class:`cosim.case.Case` that carries what :func:`cosim.system.run` needs of
    the SSP: step, stop time, the rule (the annotation's, else the defaults), the
    guidance's standoff and limits, the plant of the aircraft FMUs."""
    from guidance_fmu import GuidanceParams

    from ..case import Case

    comps = {c.name: c for c in ssp.components}
    g = {k: v for k, v in comps["guidance"].parameters.items()
         if k in GuidanceParams.__dataclass_fields__}
    try:
        guidance = GuidanceParams(**g)
    except (TypeError, ValueError) as exc:
        raise SspError(f"component 'guidance': {exc}") from None
    models = {ssp.descriptions[w].modelName for w in ("receiver", "tanker")}
    plant = PLANT_OF_MODEL.get(models.pop(), "point-mass") if len(models) == 1 else "point-mass"
    kw = {}
    if "closureRate" in ssp.rule:
        kw["closure_threshold"] = ssp.rule["closureRate"]
    if "holdTime" in ssp.rule:
        kw["hold_time"] = ssp.rule["holdTime"]
    if "rangeMax" in ssp.rule:
        kw["range_max"] = ssp.rule["rangeMax"]
    return Case(receiver={}, tanker={}, guidance=guidance, step=step, stop_time=stop_time,
                name=ssp.name, plant=plant, **kw)


def check_rendezvous_variables(ssp: SspSystem, case) -> None:
    """The outputs the rule and the recorded columns read must be there."""
    from .. import system

    need = set(system.recorded(case)) | {f"{who}.{v}" for who in ("receiver", "tanker")
                                         for v in system.AIRCRAFT_WATCHED}
    for ref in sorted(need):
        inst, var = ref.split(".", 1)
        v = {x.name: x for x in ssp.descriptions[inst].modelVariables}.get(var)
        if v is None or v.causality != "output":
            raise SspError(f"component '{inst}' has no output '{var}': the rendezvous rule "
                           f"(components guidance, receiver, tanker) reads {ref}; rename the "
                           f"components to run the system without it")


def outputs_of(ssp: SspSystem) -> list[str]:
    """Every output of every component, ``instance.variable``, in declaration order."""
    return [f"{c.name}.{v.name}" for c in ssp.components
            for v in ssp.descriptions[c.name].modelVariables
            if v.causality == "output" and _ssp_type(v) in ("Real", "Integer", "Boolean")]


def step_and_stop(ssp: SspSystem, step: float | None, stop_time: float | None) -> tuple:
    step = step if step is not None else ssp.step
    stop = stop_time if stop_time is not None else ssp.stop_time
    if step is None:
        raise SspError("the SSP gives no communication step (SSP 1.0 has none; this "
                       "project's exports carry it in an annotation): give --step")
    if stop is None:
        raise SspError("the SSP's ssd:DefaultExperiment gives no stopTime: give --stop-time")
    for label, v in (("--step", step), ("--stop-time", stop)):
        if not (math.isfinite(v) and v > 0):
            raise SspError(f"{label} = {v!r} s must be a positive number")
    return step, stop


def run_ssp(ssp: SspSystem, step: float, stop_time: float, progress=None):
    """Run ``ssp`` on :class:`cosim.master.Master` (Jacobi).  Returns ``(case,
    result)``: with the rendezvous rule, the :class:`cosim.case.Case` it ran and a
    :class:`cosim.case.Result`; without, ``(None, cosim.master.MasterResult)`` with
    every output recorded.  ``progress(t)`` about once per simulated second.  An
    ill-formed system (a connection between unknown variables, other types or
    units) raises :class:`SspError`."""
    from .. import system
    from ..master import FMUFileError, Master, MasterError

    try:
        master = Master(ssp.components, ssp.connections, step=step)
    except FMUFileError:
        raise
    except MasterError as exc:
        raise SspError(f"the system cannot run: {exc}") from None
    with master:
        if ssp.rendezvous:
            case = rendezvous_case(ssp, step, stop_time)
            check_rendezvous_variables(ssp, case)
            return case, system.run(case, master, progress=(
                None if progress is None else lambda t, rng: progress(t)))
        return None, master.run(stop_time, record=outputs_of(ssp), progress=(
            None if progress is None else lambda t, watched: progress(t)))
