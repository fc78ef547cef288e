"""Build the project's FMI 2.0 co-simulation FMUs with pythonfmu.

``build_fmus(out_dir, names=None)`` stages each FMU's script together with the
project code it needs, runs pythonfmu's builder in a fresh Python subprocess
(so the calling process never imports the FMU scripts), and then completes
the model description inside the zip:

* ``UnitDefinitions`` for every unit used (SI base-unit exponents);
* checks that every variable has a description and every Real a unit;
* ``ModelStructure`` with ``Outputs`` and ``InitialUnknowns``;
* checks the start values (present for inputs and parameters, absent for
  calculated outputs);
* checks that the bundled Python code imports nothing beyond the standard
  library, pythonfmu (bundled by pythonfmu itself) and the bundled modules;
  the one exception is a third-party module a spec declares in ``requires``
  (JSBSimAircraft needs ``jsbsim`` from the host's Python at run time).

Staging layout of every FMU's ``resources/`` folder::

    <script>.py                 the FMU script (unique module name)
    rendezvous_fmu_base.py      copy of cosim/fmi_slave_base.py
    <package>/...               each bundled project package (e.g. plant_models)
    pythonfmu/...               added by pythonfmu

A new FMU is added by appending an :class:`FmuSpec` to :data:`FMU_SPECS` (or
calling :func:`register_fmu`); its script subclasses
``rendezvous_fmu_base.FmuSlaveBase`` (see :mod:`cosim.fmi_slave_base`).
"""

from __future__ import annotations

import ast
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence

from fmus import binary as fmu_binary

__all__ = [
    "FmuSpec",
    "FMU_SPECS",
    "BASE_MODULE_NAME",
    "BuildError",
    "register_fmu",
    "build_fmus",
    "complete_model_description",
    "last_build_seconds",
]

HERE = Path(__file__).resolve().parent
SCRIPTS = HERE / "fmu_scripts"
BASE_SOURCE = HERE / "fmi_slave_base.py"
#: Module name of the shared base class inside every FMU.
BASE_MODULE_NAME = "rendezvous_fmu_base"

#: SI base-unit exponents of the units the FMUs may use.
UNIT_EXPONENTS: Dict[str, Dict[str, int]] = {
    "1": {},
    "m": {"m": 1},
    "s": {"s": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/m": {"m": -1},
}


class BuildError(RuntimeError):
    """The FMU could not be built or its model description is incomplete."""


@dataclass(frozen=True)
class FmuSpec:
    """How to build one FMU.

    name:      model identifier, i.e. the ``.fmu`` file stem; must equal the
               slave class's ``model_name``.
    script:    path of the FMU script (its file name is the module name inside
               the host process, so it must be unique among all FMUs).
    packages:  importable project packages to bundle into ``resources/``.
    optional:  skipped by ``build_fmus(names=None)`` when the script does not
               exist (yet).
    requires:  third-party modules the FMU imports at run time and does not
               bundle (the host's Python must provide them).  Only
               JSBSimAircraft has one: ``jsbsim``, a compiled flight-dynamics
               library with its aircraft data.
    fmi:       FMI version: 2 (pythonfmu, over this module's base class) or 3
               (pythonfmu3; built by :mod:`cosim.build_fmi3`).
    """

    name: str
    script: Path
    packages: tuple = ("plant_models",)
    optional: bool = False
    requires: tuple = ()
    fmi: int = 2


def _package_dir(package: str) -> Path:
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise BuildError(f"cannot find the package {package!r} to bundle")
    return Path(list(spec.submodule_search_locations)[0])


def _guidance_script(name: str = "rendezvous_guidance_fmu.py") -> Path:
    try:
        return _package_dir("guidance_fmu") / name
    except BuildError:
        return Path("guidance_fmu") / name


#: All known FMUs, in build order.
FMU_SPECS: List[FmuSpec] = [
    FmuSpec("PointMassAircraft", SCRIPTS / "point_mass_aircraft_fmu.py"),
    FmuSpec("WindField", SCRIPTS / "wind_field_fmu.py"),
    FmuSpec("FlightPlan", SCRIPTS / "flight_plan_fmu.py"),
    FmuSpec("RendezvousGuidance", _guidance_script(), packages=("guidance_fmu",), optional=True),
    FmuSpec("JSBSimAircraft", SCRIPTS / "jsbsim_aircraft_fmu.py", requires=("jsbsim",)),
    FmuSpec("RendezvousGuidanceFmi3", _guidance_script("rendezvous_guidance_fmu3.py"),
            packages=("guidance_fmu",), optional=True, fmi=3),
]


def register_fmu(spec: FmuSpec) -> None:
    """Add or replace (by name) an FMU specification."""
    for i, old in enumerate(FMU_SPECS):
        if old.name == spec.name:
            FMU_SPECS[i] = spec
            return
    FMU_SPECS.append(spec)


_last_build_seconds: Dict[str, float] = {}


def last_build_seconds() -> Dict[str, float]:
    """Timings of the last :func:`build_fmus` call: 'pythonfmu' (subprocess),
    'postprocess' and 'total', in seconds."""
    return dict(_last_build_seconds)


# --------------------------------------------------------------------------- build
_DRIVER = r"""
import json, sys
from pythonfmu.builder import FmuBuilder
for job in json.loads(sys.argv[1]):
    FmuBuilder.build_FMU(job["script"], dest=job["dest"], project_files=job["project_files"],
                         canGetAndSetFMUstate=True, canSerializeFMUstate=True)
"""


def _select(names: Optional[Iterable[str]]) -> List[FmuSpec]:
    by_name = {s.name: s for s in FMU_SPECS}
    if names is None:
        return [s for s in FMU_SPECS if not (s.optional and not Path(s.script).is_file())]
    selected = []
    for n in names:
        if n not in by_name:
            raise BuildError(f"unknown FMU {n!r}; known: {sorted(by_name)}")
        if not Path(by_name[n].script).is_file():
            raise BuildError(f"FMU {n!r}: script {by_name[n].script} does not exist")
        selected.append(by_name[n])
    return selected


def _check_unique_modules(specs: Sequence[FmuSpec]) -> None:
    seen: Dict[str, str] = {}
    for s in specs:
        stem = Path(s.script).stem
        reserved = {BASE_MODULE_NAME, "pythonfmu", "pythonfmu3", *s.packages}
        if stem in reserved:
            raise BuildError(f"FMU {s.name}: script module name {stem!r} clashes with a bundled module")
        if stem in seen:
            raise BuildError(f"FMUs {seen[stem]} and {s.name} use the same script module name "
                             f"{stem!r}; every FMU script needs a unique file name")
        seen[stem] = s.name


def _package_ignore(directory, names):
    """shutil.copytree ignore for a bundled package: caches, and the FMU scripts that
    live in it (each belongs to its own FMU's top level, e.g. the FMI 3.0 guidance
    script imports pythonfmu3, which the FMI 2.0 FMU does not bundle)."""
    scripts = {Path(s.script).name for s in FMU_SPECS}
    return {n for n in names if n == "__pycache__" or n.endswith((".pyc", ".pyo"))
            or n in scripts}


def _needs_unbundled(path: Path, spec: FmuSpec) -> bool:
    """True if the module at ``path`` imports a third-party module that ``spec``
    neither bundles nor declares in ``requires`` (e.g. plant_models.jsbsim_aircraft,
    which imports jsbsim, in the point-mass FMUs)."""
    allowed = {BASE_MODULE_NAME, "pythonfmu", "cosim", *spec.packages, *spec.requires,
               *sys.stdlib_module_names}
    try:
        imported = _top_level_imports(path.read_text(encoding="utf-8"), str(path))
    except (OSError, SyntaxError, UnicodeDecodeError):
        return False
    return bool(imported - allowed)


def _imported_modules(source: str, filename: str, package: str) -> set:
    """Dotted names a module imports, relative imports resolved against ``package``
    (``from a import b`` gives both ``a`` and ``a.b``)."""
    names = set()
    for node in ast.walk(ast.parse(source, filename=filename)):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join([package] + ([base] if base else []))
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)
    return names


def _stage(spec: FmuSpec, root: Path) -> dict:
    stage = root / f"stage_{spec.name}"
    stage.mkdir()
    script = stage / Path(spec.script).name
    shutil.copy2(spec.script, script)
    base = stage / f"{BASE_MODULE_NAME}.py"
    shutil.copy2(BASE_SOURCE, base)
    project_files = [str(base)]
    left_out = set()
    for pkg in spec.packages:
        dst = stage / pkg

        def ignore(directory, names, pkg=pkg):
            skip = set(_package_ignore(directory, names))
            for n in names:
                if n.endswith(".py") and n not in skip and _needs_unbundled(Path(directory) / n, spec):
                    skip.add(n)
                    left_out.add(f"{pkg}.{n[:-3]}")
            return skip

        shutil.copytree(_package_dir(pkg), dst, ignore=ignore)
        project_files.append(str(dst))
    if left_out:   # nothing bundled may import what was left out
        for f in [script, *stage.rglob("*.py")]:
            rel = f.relative_to(stage)
            package = ".".join(rel.parts[:-1])
            hits = _imported_modules(f.read_text(encoding="utf-8"), str(f), package) & left_out
            if hits:
                raise BuildError(f"FMU {spec.name}: {rel} imports {', '.join(sorted(hits))}, "
                                 f"which needs a third-party module the FMU does not declare "
                                 f"(FmuSpec.requires)")
    return {"script": str(script), "dest": str(root / "out"), "project_files": project_files}


def build_fmus(out_dir, names: Optional[Iterable[str]] = None) -> List[Path]:
    """Build the FMUs ``names`` (default: all available) into ``out_dir``.

    Returns the paths of the written ``.fmu`` files, in build order.  Raises
    :class:`BuildError` on any failure (nothing is written for a failed
    FMU).  The temporary staging directory is always removed.
    """
    t_start = time.perf_counter()
    specs = _select(names)
    if not specs:
        return []
    _check_unique_modules(specs)
    fmi3 = [s for s in specs if s.fmi == 3]   # built by cosim.build_fmi3
    specs = [s for s in specs if s.fmi != 3]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results: List[Path] = []
    try:
        binary = fmu_binary.compile_fmi2(fmu_binary.cache_dir()) if specs else None
    except (fmu_binary.CompilerMissing, RuntimeError) as exc:
        raise BuildError(str(exc)) from None
    with tempfile.TemporaryDirectory(prefix="rendezvous_fmu_build_") as tmp:
        root = Path(tmp)
        (root / "out").mkdir()
        jobs = [_stage(s, root) for s in specs]
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
        env.pop("PYTHONPATH", None)  # the staged copies, not the source tree, must be used
        t0 = time.perf_counter()
        # One interpreter per FMU: pythonfmu imports each script at build time, and a
        # package imported for one FMU (from its staged, trimmed copy) must not be the
        # one the next FMU's script finds in sys.modules.
        for spec, job in zip(specs, jobs):
            proc = subprocess.run([sys.executable, "-c", _DRIVER, json.dumps([job])],
                                  cwd=root, env=env, capture_output=True, text=True)
            if proc.returncode != 0:
                raise BuildError(f"pythonfmu build of {spec.name} failed (exit "
                                 f"{proc.returncode}):\n{proc.stderr[-4000:]}")
        t1 = time.perf_counter()
        for spec in specs:
            built = root / "out" / f"{spec.name}.fmu"
            if not built.is_file():
                produced = sorted(p.name for p in (root / "out").iterdir())
                raise BuildError(f"FMU {spec.name}: pythonfmu produced {produced}, not {built.name}; "
                                 f"the slave class's model_name must be {spec.name!r}")
            final = out_dir / f"{spec.name}.fmu"
            partial = out_dir / f".{spec.name}.fmu.partial"
            _postprocess(built, partial, spec, binary)
            os.replace(partial, final)
            results.append(final)
        if fmi3:
            from .build_fmi3 import build_fmi3_fmus
            results += build_fmi3_fmus(fmi3, out_dir)
        t2 = time.perf_counter()
    _last_build_seconds.clear()
    _last_build_seconds.update(pythonfmu=t1 - t0, postprocess=t2 - t1,
                               total=time.perf_counter() - t_start)
    return results


# ------------------------------------------------------------------ post-processing
def complete_model_description(xml: bytes) -> bytes:
    """Return a completed copy of a pythonfmu ``modelDescription.xml``.

    Adds ``UnitDefinitions`` and rebuilds ``ModelStructure`` (Outputs and
    InitialUnknowns).  Raises :class:`BuildError` listing every variable that
    lacks a description, a unit (Real) or a required start value, or that
    uses an unknown unit.
    """
    root = ET.fromstring(xml)
    variables = root.find("ModelVariables")
    if variables is None:
        raise BuildError("modelDescription.xml has no ModelVariables")
    problems = []
    units_used = set()
    outputs, initial_unknowns = [], []
    for index, sv in enumerate(variables.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        causality = sv.get("causality", "local")
        initial = sv.get("initial")
        if not sv.get("description"):
            problems.append(f"{name}: no description")
        type_elem = next(iter(sv), None)
        if type_elem is None:
            problems.append(f"{name}: no type element")
            continue
        if type_elem.tag == "Real":
            unit = type_elem.get("unit")
            if not unit:
                problems.append(f"{name}: Real without unit")
            elif unit not in UNIT_EXPONENTS:
                problems.append(f"{name}: unit {unit!r} has no definition (known: {sorted(UNIT_EXPONENTS)})")
            else:
                units_used.add(unit)
        needs_start = causality in ("parameter", "input") or initial in ("exact", "approx")
        has_start = "start" in type_elem.attrib
        if needs_start and not has_start:
            problems.append(f"{name}: {causality} without start value")
        if causality == "output":
            outputs.append(index)
            if initial in (None, "calculated", "approx"):
                initial_unknowns.append(index)
                if initial in (None, "calculated") and has_start:
                    problems.append(f"{name}: calculated output must not have a start value")
    if problems:
        raise BuildError("incomplete model description:\n  " + "\n  ".join(problems))

    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    if units_used:
        unit_defs = ET.Element("UnitDefinitions")
        for unit in sorted(units_used):
            u = ET.SubElement(unit_defs, "Unit", name=unit)
            ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in UNIT_EXPONENTS[unit].items()})
        # schema order: ModelExchange?, CoSimulation?, UnitDefinitions?, TypeDefinitions?, ...
        children = list(root)
        pos = 0
        for i, child in enumerate(children):
            if child.tag in ("ModelExchange", "CoSimulation"):
                pos = i + 1
        root.insert(pos, unit_defs)

    for old in root.findall("ModelStructure"):
        root.remove(old)
    structure = ET.SubElement(root, "ModelStructure")
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for i in outputs:
            ET.SubElement(node, "Unknown", index=str(i))
    if initial_unknowns:
        node = ET.SubElement(structure, "InitialUnknowns")
        for i in initial_unknowns:
            ET.SubElement(node, "Unknown", index=str(i))

    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _top_level_imports(source: str, filename: str) -> set:
    names = set()
    for node in ast.walk(ast.parse(source, filename=filename)):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def _check_runtime_imports(zf: zipfile.ZipFile, spec: FmuSpec) -> None:
    """Every import in the bundled project code must be satisfiable from the
    standard library or from the FMU's own resources (or be one of the
    spec's declared run-time requirements)."""
    bundled = {BASE_MODULE_NAME, "pythonfmu", *spec.packages, Path(spec.script).stem,
               *spec.requires}
    stdlib = set(sys.stdlib_module_names)
    offenders = []
    for info in zf.infolist():
        name = info.filename
        if not (name.startswith("resources/") and name.endswith(".py")):
            continue
        if name.startswith("resources/pythonfmu/"):
            continue  # pythonfmu's own copy (it imports only the standard library at run time)
        imported = _top_level_imports(zf.read(info).decode("utf-8"), name)
        # the source-tree fallback of the scripts is never taken inside the FMU
        imported.discard("cosim")
        missing = sorted(m for m in imported if m not in stdlib and m not in bundled)
        if missing:
            offenders.append(f"{name}: {', '.join(missing)}")
    if offenders:
        raise BuildError(f"FMU {spec.name} would need modules it does not bundle:\n  "
                         + "\n  ".join(offenders))


def _postprocess(src: Path, dst: Path, spec: FmuSpec, binary: Path) -> None:
    """Write the finished FMU: completed model description, and the project's own
    binary (:mod:`fmus.binary`) with its bridge and run-time configuration in place
    of pythonfmu's wrappers."""
    with zipfile.ZipFile(src) as zin:
        _check_runtime_imports(zin, spec)
        try:
            xml = complete_model_description(zin.read("modelDescription.xml"))
        except BuildError as exc:
            raise BuildError(f"FMU {spec.name}: {exc}") from None
        guid = ET.fromstring(xml).get("guid")
        module = zin.read("resources/slavemodule.txt").decode("utf-8").strip()
        with zipfile.ZipFile(dst, "w", compression=zipfile.ZIP_DEFLATED) as zout:
            zout.writestr("modelDescription.xml", xml)
            for info in zin.infolist():
                if (info.filename == "modelDescription.xml" or info.is_dir()
                        or info.filename.startswith("binaries/")):
                    continue
                zout.writestr(info.filename, zin.read(info), compress_type=zipfile.ZIP_DEFLATED)
            zout.write(binary, f"binaries/{fmu_binary.PLATFORM}/{spec.name}.so")
            zout.write(fmu_binary.BRIDGE_SOURCE, f"resources/{fmu_binary.BRIDGE_MODULE}.py")
            zout.write(fmu_binary.BRIDGE_COMMON_SOURCE,
                       f"resources/{fmu_binary.BRIDGE_COMMON_MODULE}.py")
            zout.writestr(f"resources/{fmu_binary.RUNTIME_CONFIG}",
                          fmu_binary.runtime_config(guid, module))
            for name in (*fmu_binary.FMI2_SOURCES, *fmu_binary.HEADERS):
                zout.write(fmu_binary.NATIVE / name, f"sources/{name}")


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m cosim.build [--out DIR] [NAME ...]``"""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m cosim.build", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="fmus", help="output directory (default: fmus/)")
    parser.add_argument("names", nargs="*", help="FMUs to build (default: all available)")
    args = parser.parse_args(argv)
    paths = build_fmus(args.out, args.names or None)
    for p in paths:
        print(p)
    t = last_build_seconds()
    if t:
        print(f"built {len(paths)} FMU(s) in {t['total']:.2f} s "
              f"(pythonfmu {t['pythonfmu']:.2f} s, post-processing {t['postprocess']:.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
