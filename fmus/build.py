"""Build the project's FMUs, each as FMI 2.0 and as FMI 3.0 from one declaration.

Every FMU is one script in ``fmus/scripts/`` (a slave of the FMU base,
``rendezvous_fmu_base``, on pythonfmu) and one line in :data:`FMU_SPECS` (its
name, the project packages it bundles, the third-party modules it needs from the
host's Python).  Its FMI 3.0 build is named :func:`versioned_name` ``(name, 3)``.
``build_fmus(out_dir, names)`` builds each the same way:

1. **stage** the script, the modules that sit beside every script
   (:data:`SHARED_MODULES`: the FMI 2.0 base ``rendezvous_fmu_base`` and the unit
   table ``rendezvous_units``) and its packages, whole, into a temporary folder; a
   package module that needs a third-party module the FMU does not declare is
   bundled but must not be imported by anything the FMU runs;
2. run pythonfmu's builder on it in a **fresh Python subprocess** (the
   calling process never imports the script, and no package imported for one FMU
   is in ``sys.modules`` for the next), once for both FMI versions;
3. **complete** the FMI 2.0 model description (``UnitDefinitions``,
   ``ModelStructure``; :func:`complete_model_description`: every variable has a
   description and every real a defined unit) and derive the FMI 3.0 one from it
   (:func:`fmus.fmi3_description.fmi3_model_description`); the bundled code imports
   nothing beyond the standard library, the framework and what the FMU bundles or
   declares;
4. put in the project's **own binary** of each version (compiled once per build by
   :mod:`fmus.binary`), its Python bridge, the run-time configuration and the C
   sources, in place of the framework's binaries;
5. **write** each ``.fmu`` atomically (a ``.partial`` file of this build's own, then
   rename: two builds into one folder never share a temporary name).

The staging folder is ``rendezvous_fmu_build_<pid>-*`` in the temporary folder; one
left by a killed build is removed by the next (:mod:`fmus.scratch`).

Nothing is written for an FMU whose build fails; :class:`BuildError` says why.
"""

from __future__ import annotations

import ast
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence

from fmus import binary as fmu_binary, scratch, source_listing, trusted
from fmus.fmi3_description import fmi3_model_description

__all__ = ["FmuSpec", "FMU_SPECS", "versioned_name", "FMI3_SUFFIX", "SCRIPTS", "BASE_MODULE_NAME", "UNIT_EXPONENTS",
           "FINGERPRINT_FILE", "BuildError", "build_fmus", "source_fingerprint",
           "write_fingerprint",
           "complete_model_description", "FMI_VERSIONS"]

#: The FMU scripts and the modules every script finds beside it.
SCRIPTS = Path(__file__).resolve().parent / "scripts"
#: Module name of the FMU base class inside every FMU (and in ``SCRIPTS``).
BASE_MODULE_NAME = "rendezvous_fmu_base"
#: Modules of ``SCRIPTS`` bundled beside every script.
SHARED_MODULES = (BASE_MODULE_NAME, "rendezvous_units")
#: The FMI versions every FMU is built as.
FMI_VERSIONS = (2, 3)


def _units() -> Dict[str, Dict[str, int]]:
    spec = importlib.util.spec_from_file_location("rendezvous_units", SCRIPTS / "rendezvous_units.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.UNIT_EXPONENTS


#: SI base-unit exponents of the units the FMUs may use (``scripts/rendezvous_units.py``).
UNIT_EXPONENTS: Dict[str, Dict[str, int]] = _units()


#: What the FMI 3.0 build of an FMU adds to its name (file stem and model identifier).
FMI3_SUFFIX = "Fmi3"


def versioned_name(name: str, fmi: int) -> str:
    """The model identifier (and ``.fmu`` file stem) of FMU ``name`` built as FMI ``fmi``:
    ``name`` itself for FMI 2.0, ``name + FMI3_SUFFIX`` for FMI 3.0."""
    if fmi not in (2, 3):
        raise ValueError(f"FMI version must be 2 or 3, not {fmi!r}")
    return name if fmi == 2 else name + FMI3_SUFFIX


class BuildError(RuntimeError):
    """The FMU could not be built or its model description is incomplete."""


@dataclass(frozen=True)
class FmuSpec:
    """How to build one FMU (as FMI 2.0 and as FMI 3.0).

    name:      model identifier of the FMI 2.0 build, i.e. the ``.fmu`` file stem;
               must equal the slave class's model name (the FMI 3.0 build's is
               :func:`versioned_name` ``(name, 3)``).
    script:    file name of the FMU script in :data:`SCRIPTS` (its stem is the
               module name inside the host process, so it must be unique).
    packages:  importable project packages to bundle into ``resources/``.
    requires:  third-party modules the FMU imports at run time and does not
               bundle (the host's Python must provide them).  Only
               JSBSimAircraft has one: ``jsbsim``, a compiled flight-dynamics
               library with its aircraft data.
    """

    name: str
    script: str
    packages: tuple = ("plant_models",)
    requires: tuple = ()

    @property
    def path(self) -> Path:
        return SCRIPTS / self.script

    @property
    def module(self) -> str:
        return Path(self.script).stem


#: All FMUs, in build order.
FMU_SPECS: List[FmuSpec] = [
    FmuSpec("PointMassAircraft", "point_mass_aircraft_fmu.py"),
    FmuSpec("WindField", "wind_field_fmu.py"),
    FmuSpec("FlightPlan", "flight_plan_fmu.py"),
    FmuSpec("RendezvousGuidance", "rendezvous_guidance_fmu.py", packages=("guidance_fmu",)),
    FmuSpec("JSBSimAircraft", "jsbsim_aircraft_fmu.py", requires=("jsbsim",)),
    FmuSpec("Datalink", "datalink_fmu.py"),
]


@dataclass(frozen=True)
class _Flavour:
    """What differs between the FMI 2.0 and the FMI 3.0 build of an FMU."""

    token: str                     # model-description attribute the binary checks
    platform: str                  # binaries/<platform>/
    compile: Callable[[Path], Path]
    sources: tuple                 # C sources copied into sources/
    # the version's model description from the completed FMI 2.0 one and its name
    description: Callable[[bytes, str], bytes]


def complete_model_description(xml: bytes) -> bytes:
    """Return a completed copy of a pythonfmu (FMI 2.0) ``modelDescription.xml``.

    Adds ``UnitDefinitions`` and rebuilds ``ModelStructure`` (Outputs and
    InitialUnknowns, with the ``dependencies`` the slave declared).  Raises :class:`BuildError` listing every variable that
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

    # the dependencies the slave declared (the FMU base writes them: its to_xml), kept
    # as they are; an Unknown without them may depend on every known
    declared = {}
    for old in root.findall("ModelStructure"):
        for part in ("Outputs", "InitialUnknowns"):
            for unknown in old.iterfind(f"{part}/Unknown"):
                attrs = {k: unknown.get(k) for k in ("dependencies", "dependenciesKind")
                         if unknown.get(k) is not None}
                declared[(part, unknown.get("index"))] = attrs
        root.remove(old)
    structure = ET.SubElement(root, "ModelStructure")
    for part, indices in (("Outputs", outputs), ("InitialUnknowns", initial_unknowns)):
        if indices:
            node = ET.SubElement(structure, part)
            for i in indices:
                ET.SubElement(node, "Unknown", index=str(i), **declared.get((part, str(i)), {}))

    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


_FLAVOURS = {
    2: _Flavour("guid", fmu_binary.PLATFORM, fmu_binary.compile_fmi2, fmu_binary.FMI2_SOURCES,
                lambda xml, name: source_listing.with_fmi2_listing(xml, fmu_binary.FMI2_SOURCES)),
    3: _Flavour("instantiationToken", fmu_binary.FMI3_PLATFORM, fmu_binary.compile_fmi3,
                fmu_binary.FMI3_SOURCES, fmi3_model_description),
}

# The builder, run in a fresh interpreter per FMU; the stage folder is on sys.path
# so that the script finds the modules beside it, as it does inside the FMU.
_DRIVER = r"""
import json, sys
job = json.loads(sys.argv[1])
sys.path.insert(0, job["stage"])
from pythonfmu.builder import FmuBuilder
FmuBuilder.build_FMU(job["script"], dest=job["dest"], project_files=job["project_files"],
                     canGetAndSetFMUstate=True, canSerializeFMUstate=True)
"""


#: File in an output folder that records the sources its FMUs were built from.
FINGERPRINT_FILE = ".source-fingerprint"


def source_fingerprint() -> str:
    """Hash of every file that goes into the FMUs (scripts, bridges, the binary's
    sources, the bundled packages): a changed file means a rebuild."""
    import hashlib

    here = Path(__file__).resolve().parent
    files = {*SCRIPTS.glob("*.py"), *here.glob("fmi*_bridge*.py"), *fmu_binary.NATIVE.iterdir()}
    for spec in FMU_SPECS:
        for pkg in spec.packages:
            files.update(_package_dir(pkg).rglob("*.py"))
    h = hashlib.sha256()
    for f in sorted(files):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


# --------------------------------------------------------------------------- staging
def _package_dir(package: str) -> Path:
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise BuildError(f"cannot find the package {package!r} to bundle")
    return Path(list(spec.submodule_search_locations)[0])


def _select(names: Optional[Iterable]) -> Dict[FmuSpec, List[int]]:
    """FMU spec -> the FMI versions to build of it, in build order: every FMU in both
    versions for None; a name of :data:`FMU_SPECS` as FMI 2.0, its
    :func:`versioned_name` as FMI 3.0; an :class:`FmuSpec` (an FMU from a script
    elsewhere) as FMI 2.0, or as FMI 3.0 given as ``(spec, 3)``."""
    if names is None:
        return {s: list(FMI_VERSIONS) for s in FMU_SPECS}
    by_name = {versioned_name(s.name, v): (s, v) for s in FMU_SPECS for v in FMI_VERSIONS}
    selected: Dict[FmuSpec, List[int]] = {}
    for n in names:
        if isinstance(n, FmuSpec):
            n = (n, 2)
        if isinstance(n, tuple):
            spec, version = n
        elif n in by_name:
            spec, version = by_name[n]
        else:
            raise BuildError(f"unknown FMU {n!r}; known: {sorted(by_name)}")
        if version not in selected.setdefault(spec, []):
            selected[spec].append(version)
    return selected


def _check_unique_modules(specs: Sequence[FmuSpec]) -> None:
    seen: Dict[str, str] = {}
    for s in specs:
        reserved = {*SHARED_MODULES, "pythonfmu", *s.packages}
        if s.module in reserved:
            raise BuildError(f"FMU {s.name}: script module name {s.module!r} clashes with a "
                             f"bundled module")
        if s.module in seen:
            raise BuildError(f"FMUs {seen[s.module]} and {s.name} use the same script module "
                             f"name {s.module!r}; every FMU script needs a unique file name")
        seen[s.module] = s.name


def _top_level_imports(source: str, filename: str) -> set:
    names = set()
    for node in ast.walk(ast.parse(source, filename=filename)):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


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


def _allowed_imports(spec: FmuSpec) -> set:
    """Top-level modules the bundled code of ``spec`` may import."""
    return {"pythonfmu", *SHARED_MODULES, spec.module, *spec.packages, *spec.requires,
            *sys.stdlib_module_names}


def _needs_unbundled(path: Path, spec: FmuSpec) -> bool:
    """True if the module at ``path`` imports a third-party module that ``spec``
    neither bundles nor declares in ``requires`` (e.g. plant_models.jsbsim_aircraft,
    which imports jsbsim, in the point-mass FMUs)."""
    try:
        imported = _top_level_imports(path.read_text(encoding="utf-8"), str(path))
    except (OSError, SyntaxError, UnicodeDecodeError):
        return False
    return bool(imported - _allowed_imports(spec))


def _inert_modules(stage: Path, script: Path, spec: FmuSpec) -> set:
    """Bundled package modules (resources-relative paths) that import a third-party
    module the FMU does not declare, e.g. plant_models/jsbsim_aircraft.py (jsbsim) in
    the point-mass FMUs.  They are bundled all the same, so that every FMU carries
    the whole package (in one process the first FMU's copy of a package serves all
    FMUs), but nothing the FMU runs may import them: :class:`BuildError` otherwise."""
    inert = {}
    for pkg in spec.packages:
        for f in (stage / pkg).rglob("*.py"):
            if _needs_unbundled(f, spec):
                rel = f.relative_to(stage)
                inert[".".join(rel.with_suffix("").parts)] = rel.as_posix()
    if inert:
        for f in [script, *stage.rglob("*.py")]:
            rel = f.relative_to(stage)
            if rel.as_posix() in inert.values():
                continue
            hits = _imported_modules(f.read_text(encoding="utf-8"), str(f),
                                     ".".join(rel.parts[:-1])) & set(inert)
            if hits:
                raise BuildError(f"FMU {spec.name}: {rel} imports {', '.join(sorted(hits))}, "
                                 f"which needs a third-party module the FMU does not declare "
                                 f"(FmuSpec.requires)")
    return set(inert.values())


def _stage(spec: FmuSpec, root: Path) -> dict:
    stage = root / f"stage_{spec.name}"
    stage.mkdir()
    script = stage / Path(spec.script).name
    shutil.copy2(spec.path, script)
    project_files = []
    for module in SHARED_MODULES:
        shutil.copy2(SCRIPTS / f"{module}.py", stage / f"{module}.py")
        project_files.append(str(stage / f"{module}.py"))
    for pkg in spec.packages:
        shutil.copytree(_package_dir(pkg), stage / pkg,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo"))
        project_files.append(str(stage / pkg))
    return {"stage": str(stage), "script": str(script), "dest": str(root / "out"),
            "project_files": project_files, "inert": sorted(_inert_modules(stage, script, spec))}


# ----------------------------------------------------------------------------- build
def build_fmus(out_dir, names: Optional[Iterable] = None) -> List[Path]:
    """Build the FMUs ``names`` (default: all of :data:`FMU_SPECS`, each as FMI 2.0
    and FMI 3.0; see :func:`_select` for the names) into ``out_dir``.  A name may
    also be an :class:`FmuSpec` whose ``script`` is an absolute path: an FMU from a
    script outside :data:`SCRIPTS`, built the same way (the tests' own).

    Returns the paths of the written ``.fmu`` files, in build order.  Raises
    :class:`BuildError` on any failure (nothing is written for a failed FMU).
    The temporary staging folder is always removed.  A build of all FMUs records
    :func:`source_fingerprint` in ``out_dir``/:data:`FINGERPRINT_FILE`.
    """
    jobs = _select(names)
    if not jobs:
        return []
    _check_unique_modules(list(jobs))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    binaries: Dict[int, Path] = {}
    try:
        for version in sorted({v for versions in jobs.values() for v in versions}):
            binaries[version] = _FLAVOURS[version].compile(fmu_binary.cache_dir())
    except (fmu_binary.CompilerMissing, RuntimeError, trusted.UnsafeFolder) as exc:
        raise BuildError(str(exc)) from None
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONPATH", None)  # the staged copies, not the source tree, must be used
    results: List[Path] = []
    with scratch.Folder("rendezvous_fmu_build_") as tmp:   # removed, also after a kill
        root = Path(tmp)
        (root / "out").mkdir()
        for spec, versions in jobs.items():
            job = _stage(spec, root)
            proc = subprocess.run([sys.executable, "-c", _DRIVER, json.dumps(job)], cwd=root,
                                  env=env, capture_output=True, text=True)
            if proc.returncode != 0:
                raise BuildError(f"pythonfmu build of {spec.name} failed (exit "
                                 f"{proc.returncode}):\n{proc.stderr[-4000:]}")
            built = root / "out" / f"{spec.name}.fmu"
            if not built.is_file():
                produced = sorted(p.name for p in (root / "out").iterdir())
                raise BuildError(f"FMU {spec.name}: pythonfmu produced {produced}, "
                                 f"not {built.name}; the slave class's model name must be "
                                 f"{spec.name!r}")
            for version in versions:
                final = out_dir / f"{versioned_name(spec.name, version)}.fmu"
                partial = scratch.partial_file(final)   # never shared by two builds
                try:
                    _finish(built, partial, spec, version, binaries[version],
                            set(job["inert"]))
                    os.chmod(partial, file_mode())   # a file like any other, not 0600
                except BaseException:
                    partial.unlink(missing_ok=True)
                    raise
                os.replace(partial, final)
                results.append(final)
    if names is None:
        write_fingerprint(out_dir)
    return results


def file_mode() -> int:
    """The mode of a new file under this process's umask (0644 under umask 022)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_fingerprint(out_dir) -> None:
    """Record :func:`source_fingerprint` in ``out_dir``/:data:`FINGERPRINT_FILE`
    (written beside it and renamed: a concurrent reader sees the old or the new)."""
    final = Path(out_dir) / FINGERPRINT_FILE
    partial = scratch.partial_file(final)
    try:
        partial.write_text(source_fingerprint() + "\n")
        os.replace(partial, final)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise


def _check_runtime_imports(zf: zipfile.ZipFile, spec: FmuSpec, inert: set) -> None:
    """Every import in the bundled project code must be satisfiable from the
    standard library or from the FMU's own resources (or be one of the spec's
    declared run-time requirements); ``inert`` modules (resources-relative paths,
    see :func:`_inert_modules`) are never imported by the FMU."""
    allowed = _allowed_imports(spec)
    offenders = []
    for info in zf.infolist():
        name = info.filename
        if not (name.startswith("resources/") and name.endswith(".py")):
            continue
        if name.startswith("resources/pythonfmu/") or name[len("resources/"):] in inert:
            continue  # the framework's own copy (standard library only), or never imported
        imported = _top_level_imports(zf.read(info).decode("utf-8"), name)
        missing = sorted(imported - allowed)
        if missing:
            offenders.append(f"{name}: {', '.join(missing)}")
    if offenders:
        raise BuildError(f"FMU {spec.name} would need modules it does not bundle:\n  "
                         + "\n  ".join(offenders))


def _finish(src: Path, dst: Path, spec: FmuSpec, version: int, binary: Path,
            inert: set) -> None:
    """Write the finished FMU of FMI ``version``: its model description (the FMI 2.0
    one completed, the FMI 3.0 one derived from that), the framework's Python files,
    and the project's own binary with its bridge, run-time configuration and sources
    in place of the framework's binaries."""
    flavour = _FLAVOURS[version]
    name = versioned_name(spec.name, version)
    with zipfile.ZipFile(src) as zin:
        _check_runtime_imports(zin, spec, inert)
        try:
            xml = flavour.description(complete_model_description(zin.read("modelDescription.xml")),
                                      name)
        except (BuildError, ValueError) as exc:
            raise BuildError(f"FMU {name}: {exc}") from None
        token = ET.fromstring(xml).get(flavour.token)
        if not token:
            raise BuildError(f"FMU {name}: the model description has no {flavour.token}")
        module = zin.read("resources/slavemodule.txt").decode("utf-8").strip()
        with zipfile.ZipFile(dst, "w", compression=zipfile.ZIP_DEFLATED) as zout:
            zout.writestr("modelDescription.xml", xml)
            for info in zin.infolist():
                if (info.filename == "modelDescription.xml" or info.is_dir()
                        or info.filename.startswith(("binaries/", "sources/"))):
                    continue
                zout.writestr(info.filename, zin.read(info), compress_type=zipfile.ZIP_DEFLATED)
            zout.write(binary, f"binaries/{flavour.platform}/{name}.so")
            zout.write(fmu_binary.BRIDGE_SOURCE, f"resources/{fmu_binary.BRIDGE_MODULE}.py")
            zout.writestr(f"resources/{fmu_binary.RUNTIME_CONFIG}",
                          fmu_binary.runtime_config(token, module))
            for source in (*flavour.sources, *fmu_binary.HEADERS):
                zout.write(fmu_binary.NATIVE / source, f"sources/{source}")
            if version == 3:
                zout.writestr("sources/buildDescription.xml",
                              source_listing.build_description(name, flavour.sources))
