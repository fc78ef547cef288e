"""The documented tables of FMU variables, generated from the model descriptions.

Each built FMU carries its interface in ``modelDescription.xml``; this module turns
those files into one markdown table per FMU (name, causality, unit, start value of
parameters and inputs, what each output depends on at the start time, description) and
writes them into a document (``docs/fmu-variables.md``) between two marker comments::

    # FMU variables

    <!-- fmu-variables:start -->
    ... generated, do not edit ...
    <!-- fmu-variables:end -->

so the documented interface cannot drift from the FMUs: a test rebuilds the FMUs and
compares.  Numbered families of variables (the wind field's ``east_bp_1`` ..
``east_bp_32``, the flight plan's ``seg_1_start`` ..) become one row each.

Command line (``cosim.cli``; this module is the library)::

    rendezvous fmu-tables                 # print the section (FMUs built afresh)
    rendezvous fmu-tables --doc docs/fmu-variables.md          # rewrite the section
    rendezvous fmu-tables --doc docs/fmu-variables.md --check  # exit 1 if it is stale
    rendezvous fmu-tables --fmus fmus     # use already built FMUs instead

Standard library only (the build itself needs pythonfmu).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, List, Sequence

__all__ = [
    "START_MARKER",
    "END_MARKER",
    "FMU_ORDER",
    "MarkerError",
    "Row",
    "variable_rows",
    "variables_table",
    "fmu_variables_section",
    "marked_section",
    "current_section",
    "replace_section",
    "DOCUMENT",
    "update_document",
]

START_MARKER = "<!-- fmu-variables:start -->"
END_MARKER = "<!-- fmu-variables:end -->"

#: The document that holds the tables, relative to the repository root.
DOCUMENT = "docs/fmu-variables.md"

#: FMUs in the order the document lists them: the guidance first, then the plants.
FMU_ORDER = ("RendezvousGuidance", "PointMassAircraft", "JSBSimAircraft", "WindField",
             "FlightPlan", "Datalink")

_HEADER = ("| name | causality | unit | start | at the start time depends on | description |\n"
           "|---|---|---|---|---|---|\n")


class MarkerError(ValueError):
    """The document lacks the marker comments, or they are duplicated or out of order."""


@dataclass(frozen=True)
class Row:
    """One table row: a variable, or a numbered family of variables."""

    name: str          #: markdown cell, e.g. ``east_bp_{i}`` (i = 1..32)
    causality: str
    unit: str
    start: str         #: parameters and inputs, else ""
    description: str
    #: outputs: the inputs their value in Initialization Mode depends on (from
    #: ModelStructure/InitialUnknowns), "parameters only" or "every input"; else ""
    depends: str = ""


_NUMBERED = re.compile(r"^(.*?)(\d+)(\D*)$")


def _cell(text: str) -> str:
    """Text safe inside a markdown table cell."""
    return " ".join(str(text).split()).replace("|", "\\|").replace("<", "&lt;")


def _model_description(fmu_path) -> ET.Element:
    with zipfile.ZipFile(fmu_path) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def _starts(values: Sequence[str]) -> str:
    if not values or all(v == "" for v in values):
        return ""
    if len(set(values)) == 1:
        return values[0]
    return f"{values[0]} ... {values[-1]}"


def variable_rows(fmu_path) -> List[Row]:
    """The rows of one FMU's table, in model-description order.

    Variables whose names differ only in one number, with the same causality, type,
    unit and (number aside) description, share one row ``prefix{i}suffix``.
    """
    root = _model_description(fmu_path)
    groups: dict = {}
    order: list = []
    variables = root.find("ModelVariables").findall("ScalarVariable")
    depends = _initial_dependencies(root, variables)
    for index, sv in enumerate(variables, start=1):
        name = sv.get("name")
        typ = next(iter(sv))
        causality = sv.get("causality", "local")
        unit = typ.get("unit", "")
        desc = sv.get("description", "")
        start = typ.get("start", "") if causality in ("parameter", "input") else ""
        dep = depends.get(index, "every input") if causality == "output" else ""
        m = _NUMBERED.match(name)
        if m:
            number = m.group(2)
            key = ("family", m.group(1), m.group(3), causality, typ.tag, unit,
                   re.sub(rf"\b{number}\b", "{i}", desc), dep)
        else:
            key = ("single", name)
        if key not in groups:
            groups[key] = []
            order.append(key)
        groups[key].append((name, int(m.group(2)) if m else None, causality, unit, desc, start,
                            dep))

    rows = []
    for key in order:
        members = groups[key]
        if len(members) == 1:
            name, _, causality, unit, desc, start, dep = members[0]
            rows.append(Row(f"`{name}`", causality, unit, start, desc, dep))
            continue
        _, prefix, suffix, causality, _, unit, generic, dep = key
        numbers = [n for _, n, *_ in members]
        cell = f"`{prefix}{{i}}{suffix}` (i = {min(numbers)}..{max(numbers)})"
        rows.append(Row(cell, causality, unit, _starts([m[5] for m in members]), generic, dep))
    return rows


def _initial_dependencies(root: ET.Element, variables) -> dict:
    """Index of each output listed in InitialUnknowns -> what its value in
    Initialization Mode depends on, as the table says it: the inputs it names, else
    "parameters only"; "every input" when the entry has no dependencies."""
    inputs = {i for i, sv in enumerate(variables, start=1) if sv.get("causality") == "input"}
    out = {}
    for unknown in root.iterfind("ModelStructure/InitialUnknowns/Unknown"):
        index = int(unknown.get("index"))
        deps = unknown.get("dependencies")
        if deps is None:
            out[index] = "every input"
            continue
        named = [int(k) for k in deps.split()]
        used = [k for k in named if k in inputs]
        if not used:
            out[index] = "parameters only"
        elif set(used) == inputs and len(inputs) > 2:
            out[index] = "every input"
        else:
            out[index] = ", ".join(f"`{variables[k - 1].get('name')}`" for k in used)
    return out


def variables_table(fmu_path) -> str:
    """Markdown table of one FMU's variables (ends with a newline)."""
    lines = [_HEADER]
    for r in variable_rows(fmu_path):
        lines.append(f"| {r.name} | {r.causality} | {_cell(r.unit) or '-'} | {_cell(r.start)} "
                     f"| {_cell(r.depends)} | {_cell(r.description)} |\n")
    return "".join(lines)


def fmu_variables_section(fmu_dir, names: Iterable[str] = FMU_ORDER) -> str:
    """The generated section: one subsection and table per FMU.

    ``fmu_dir`` holds ``<name>.fmu`` for every name; a missing FMU is an error
    (FileNotFoundError), so a partial build cannot silently shorten the document.
    """
    fmu_dir = Path(fmu_dir)
    parts = [
        "Generated from the FMUs' model descriptions by `rendezvous fmu-tables "
        f"--doc {DOCUMENT}`; do not edit by hand (a test checks that this section "
        "matches freshly built FMUs). Units are SI; \"start\" is the default value "
        "of a parameter or an input; \"at the start time depends on\" says which "
        "inputs an output's value in Initialization Mode (and until the first step) "
        "depends on, from the model description's InitialUnknowns; after a step no "
        "output depends on an input set at that communication point.\n",
    ]
    for name in names:
        path = fmu_dir / f"{name}.fmu"
        if not path.is_file():
            raise FileNotFoundError(f"{path} does not exist; build the FMUs first "
                                    f"(rendezvous build --fmus {fmu_dir})")
        root = _model_description(path)
        parts.append(f"\n## `{name}.fmu`\n\n")
        about = root.get("description")
        if about:
            parts.append(f"{_cell(about)}.\n\n" if not about.endswith(".") else f"{_cell(about)}\n\n")
        parts.append(variables_table(path))
    return "".join(parts)


def marked_section(section: str) -> str:
    """``section`` wrapped in the marker comments, as it appears in the document."""
    return f"{START_MARKER}\n{section}{END_MARKER}"


def _marker_span(text: str) -> tuple[int, int]:
    """(start, end) of the text strictly between the markers."""
    n_start, n_end = text.count(START_MARKER), text.count(END_MARKER)
    if n_start != 1 or n_end != 1:
        raise MarkerError(f"expected exactly one {START_MARKER} and one {END_MARKER}, "
                          f"found {n_start} and {n_end}")
    i = text.index(START_MARKER) + len(START_MARKER)
    j = text.index(END_MARKER)
    if j < i:
        raise MarkerError(f"{END_MARKER} comes before {START_MARKER}")
    return i, j


def current_section(text: str) -> str:
    """The text a document holds between the markers (without the newline that
    follows the start marker)."""
    i, j = _marker_span(text)
    inner = text[i:j]
    return inner[1:] if inner.startswith("\n") else inner


def replace_section(text: str, section: str) -> str:
    """``text`` with everything between the markers replaced by ``section``."""
    i, j = _marker_span(text)
    return text[:i] + "\n" + section + text[j:]


def update_document(path, fmu_dir) -> bool:
    """Regenerate the section between the markers of the document ``path`` from the FMUs in
    ``fmu_dir``.  Returns True if the file changed (it is only written then).

    Raises :class:`MarkerError` if the markers are missing, duplicated or out of
    order; the rest of the document is never touched.
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    new = replace_section(text, fmu_variables_section(fmu_dir))
    if new == text:
        return False
    path.write_text(new, encoding="utf-8")
    return True
