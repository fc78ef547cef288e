"""The FMI 3.0 model description of an FMU, derived from its FMI 2.0 one.

Every FMU is declared once, in its script (the FMU base's variables); the build
writes the FMI 2.0 model description from that declaration and this module turns it
into the FMI 3.0 one of the same FMU, so that the two versions cannot drift apart:

* the same variables with the same value references, names, descriptions,
  causalities, variabilities, initial, start values, units and ranges, each typed as
  FMI 3.0 types it (``Real`` -> ``Float64``, ``Integer`` -> ``Int32``, ``Boolean``);
* the same units (``UnitDefinitions`` as FMI 2.0 writes them is valid FMI 3.0);
* the same dependencies, ``ModelStructure``'s ``Unknown`` elements (by 1-based
  index) becoming ``Output`` and ``InitialUnknown`` (by value reference);
* the same capabilities: ``needsExecutionTool``, variable step sizes, FMU state get,
  set and serialization; no event mode.  The FMI 2.0 ``SourceFiles`` listing is left
  out (FMI 3.0 lists the sources in ``sources/buildDescription.xml``).

The FMI 3.0 build has its own model identifier (``fmus.build.versioned_name``) and
instantiation token (derived from the FMI 2.0 GUID, so one build gives one pair).
FMI 3.0 asks for exactly one independent variable: ``time`` (s), listed first, with
the value reference after the FMU's last variable (:func:`time_value_reference`; the
FMI 3.0 bridge serves it as the instance's time).
"""

from __future__ import annotations

import uuid
import xml.etree.ElementTree as ET

__all__ = ["TYPES", "fmi3_model_description"]

#: FMI 2.0 type element -> FMI 3.0 variable element.
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}

#: Attributes of the FMI 2.0 root kept as they are.
_ROOT = ("description", "author", "version", "copyright", "license", "generationTool",
         "generationDateAndTime", "variableNamingConvention")
#: Of ``<CoSimulation>``: FMI 2.0 name -> FMI 3.0 name.
_COSIM = {"needsExecutionTool": "needsExecutionTool",
          "canHandleVariableCommunicationStepSize": "canHandleVariableCommunicationStepSize",
          "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess",
          "canGetAndSetFMUstate": "canGetAndSetFMUState",
          "canSerializeFMUstate": "canSerializeFMUState"}
#: Of a variable (``ScalarVariable``), then of its type element.
_VARIABLE = ("name", "valueReference", "description", "causality", "variability", "initial")
_TYPE = ("declaredType", "quantity", "unit", "displayUnit", "relativeQuantity", "min", "max",
         "nominal", "unbounded", "start")


def time_value_reference(n_variables: int) -> int:
    """The value reference of the independent variable ``time`` of an FMU with
    ``n_variables`` variables (numbered from 0 as pythonfmu numbers them)."""
    return n_variables


def instantiation_token(guid: str) -> str:
    """The FMI 3.0 build's instantiation token: a UUID derived from the FMI 2.0 GUID."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_OID, f"fmi3:{guid}")) + "}"


def fmi3_model_description(xml2: bytes, model_identifier: str) -> bytes:
    """The FMI 3.0 model description of the FMU whose (completed) FMI 2.0 model
    description is ``xml2``, under ``model_identifier`` (also its model name)."""
    old = ET.fromstring(xml2)
    if old.get("fmiVersion") != "2.0":
        raise ValueError(f"not an FMI 2.0 model description (fmiVersion "
                         f"{old.get('fmiVersion')!r})")
    root = ET.Element("fmiModelDescription", fmiVersion="3.0", modelName=model_identifier,
                      instantiationToken=instantiation_token(old.get("guid", "")))
    for key in _ROOT:
        if old.get(key) is not None:
            root.set(key, old.get(key))
    cosim = old.find("CoSimulation")
    if cosim is None:
        raise ValueError("the FMI 2.0 model description has no <CoSimulation>")
    new_cosim = ET.SubElement(root, "CoSimulation", modelIdentifier=model_identifier)
    for key2, key3 in _COSIM.items():
        if cosim.get(key2) is not None:
            new_cosim.set(key3, cosim.get(key2))
    new_cosim.set("hasEventMode", "false")
    units = old.find("UnitDefinitions")
    if units is None:
        units = ET.Element("UnitDefinitions")
    if not any(u.get("name") == "s" for u in units):    # the independent variable's
        ET.SubElement(ET.SubElement(units, "Unit", name="s"), "BaseUnit", s="1")
    root.append(units)
    categories = old.find("LogCategories")
    if categories is not None:
        for category in categories:
            text = category.get("description")
            if text:
                category.set("description", text.replace("fmi2", "fmi3"))
        root.append(categories)
    variables = ET.SubElement(root, "ModelVariables")
    scalars = old.findall("ModelVariables/ScalarVariable")
    ET.SubElement(variables, "Float64", name="time",
                  valueReference=str(time_value_reference(len(scalars))),
                  description="simulation time", causality="independent",
                  variability="continuous", unit="s")
    vr_of_index = {}
    for index, sv in enumerate(scalars, start=1):
        type_elem = next(iter(sv))
        if type_elem.tag not in TYPES:
            raise ValueError(f"variable {sv.get('name')}: no FMI 3.0 type for {type_elem.tag}")
        var = ET.SubElement(variables, TYPES[type_elem.tag])
        for key in _VARIABLE:
            if sv.get(key) is not None:
                var.set(key, sv.get(key))
        for key in _TYPE:
            if type_elem.get(key) is not None:
                var.set(key, type_elem.get(key))
        vr_of_index[str(index)] = sv.get("valueReference")
    structure = ET.SubElement(root, "ModelStructure")
    for part, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for unknown in old.iterfind(f"ModelStructure/{part}/Unknown"):
            node = ET.SubElement(structure, tag, valueReference=vr_of_index[unknown.get("index")])
            deps = unknown.get("dependencies")
            if deps is not None:
                node.set("dependencies", " ".join(vr_of_index[i] for i in deps.split()))
            kinds = unknown.get("dependenciesKind")
            if kinds is not None:
                node.set("dependenciesKind", kinds)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
