"""Build the project's FMI 3.0 co-simulation FMUs with pythonfmu3.

:func:`cosim.build.build_fmus` hands every :class:`~cosim.build.FmuSpec` with
``fmi=3`` to :func:`build_fmi3_fmus`.  Such a script subclasses pythonfmu3's
``Fmi3Slave`` directly (the FMI 2.0 base class ``rendezvous_fmu_base`` is not
bundled) and declares its units itself: pythonfmu3 writes ``UnitDefinitions``,
``unit`` attributes and the ``ModelStructure``, so nothing is rewritten after the
build.  What is done here:

* stage the script and its project packages and run pythonfmu3's builder in a fresh
  Python subprocess (the calling process never imports the script);
* check the model description: FMI 3.0, every variable described, every Float64
  with a unit that ``UnitDefinitions`` defines;
* check that the bundled code imports nothing beyond the standard library,
  pythonfmu3 (bundled by pythonfmu3 itself) and the bundled packages;
* replace pythonfmu3's binaries and C++ sources with the project's own FMI 3.0
  binary (``fmus/native/fmi3_python.c`` over the shared Python runtime, compiled
  with the machine's C compiler by :func:`fmus.binary.compile_fmi3`), its Python
  bridge (``resources/rendezvous_fmi3_bridge.py`` with the shared
  ``resources/rendezvous_fmi_bridge_common.py``), the run-time configuration
  (``resources/rendezvous_runtime.cfg``: the instantiationToken, the module, the
  building Python) and the C sources (``sources/``).  The FMU then has one
  binary, ``binaries/x86_64-linux/<model>.so``; pythonfmu3's Windows binary is
  dropped with the rest (it is the C++ wrapper this replaces);
* declare ``canGetAndSetFMUState`` and ``canSerializeFMUState`` (the script
  implements them);
* write the FMU atomically (``.partial`` then rename).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import List, Sequence

from fmus import binary as fmu_binary

from .build import BuildError, FmuSpec, _package_dir, _package_ignore, _top_level_imports

_DRIVER = r"""
import json, sys
from pythonfmu3.builder import FmuBuilder
for job in json.loads(sys.argv[1]):
    FmuBuilder.build_FMU(job["script"], dest=job["dest"], project_files=job["project_files"],
                         canHandleVariableCommunicationStepSize=True,
                         canGetAndSetFMUState=True, canSerializeFMUState=True)
"""


def _stage(spec: FmuSpec, root: Path) -> dict:
    stage = root / f"stage_{spec.name}"
    stage.mkdir()
    script = stage / Path(spec.script).name
    shutil.copy2(spec.script, script)
    project_files = []
    for pkg in spec.packages:
        dst = stage / pkg
        shutil.copytree(_package_dir(pkg), dst, ignore=_package_ignore)
        project_files.append(str(dst))
    return {"script": str(script), "dest": str(root / "out"), "project_files": project_files}


def check_model_description(xml: bytes) -> None:
    """Raise :class:`BuildError` listing every problem of an FMI 3.0 model description:
    wrong version, a variable without description, a Float64 without unit or with a
    unit that UnitDefinitions lacks."""
    root = ET.fromstring(xml)
    problems = []
    if root.get("fmiVersion") != "3.0":
        problems.append(f"fmiVersion is {root.get('fmiVersion')!r}, not '3.0'")
    defined = {u.get("name") for u in root.iterfind("UnitDefinitions/Unit")}
    variables = root.find("ModelVariables")
    for var in (variables if variables is not None else []):
        name = var.get("name")
        if not var.get("description"):
            problems.append(f"{name}: no description")
        if var.tag in ("Float64", "Float32"):
            unit = var.get("unit")
            if not unit:
                problems.append(f"{name}: {var.tag} without unit")
            elif unit not in defined:
                problems.append(f"{name}: unit {unit!r} is not in UnitDefinitions")
    if problems:
        raise BuildError("incomplete model description:\n  " + "\n  ".join(problems))


def _check_runtime_imports(zf: zipfile.ZipFile, spec: FmuSpec) -> None:
    bundled = {"pythonfmu3", *spec.packages, Path(spec.script).stem, *spec.requires}
    stdlib = set(sys.stdlib_module_names)
    offenders = []
    for info in zf.infolist():
        name = info.filename
        if not (name.startswith("resources/") and name.endswith(".py")):
            continue
        if name.startswith("resources/pythonfmu3/"):
            continue  # pythonfmu3's own copy
        imported = _top_level_imports(zf.read(info).decode("utf-8"), name)
        missing = sorted(m for m in imported if m not in stdlib and m not in bundled)
        if missing:
            offenders.append(f"{name}: {', '.join(missing)}")
    if offenders:
        raise BuildError(f"FMU {spec.name} would need modules it does not bundle:\n  "
                         + "\n  ".join(offenders))


def build_fmi3_fmus(specs: Sequence[FmuSpec], out_dir) -> List[Path]:
    """Build the FMI 3.0 FMUs ``specs`` into ``out_dir``; returns their paths."""
    if not specs:
        return []
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results: List[Path] = []
    try:
        binary = fmu_binary.compile_fmi3(fmu_binary.cache_dir())
    except (fmu_binary.CompilerMissing, RuntimeError) as exc:
        raise BuildError(str(exc)) from None
    with tempfile.TemporaryDirectory(prefix="rendezvous_fmu3_build_") as tmp:
        root = Path(tmp)
        (root / "out").mkdir()
        jobs = [_stage(s, root) for s in specs]
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
        env.pop("PYTHONPATH", None)  # the staged copies, not the source tree, must be used
        proc = subprocess.run([sys.executable, "-c", _DRIVER, json.dumps(jobs)], cwd=root,
                              env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"pythonfmu3 build failed (exit {proc.returncode}):\n"
                             f"{proc.stderr[-4000:]}")
        for spec in specs:
            built = root / "out" / f"{spec.name}.fmu"
            if not built.is_file():
                produced = sorted(p.name for p in (root / "out").iterdir())
                raise BuildError(f"FMU {spec.name}: pythonfmu3 produced {produced}, not "
                                 f"{built.name}; the slave's modelName must be {spec.name!r}")
            with zipfile.ZipFile(built) as zf:
                _check_runtime_imports(zf, spec)
                try:
                    check_model_description(zf.read("modelDescription.xml"))
                except BuildError as exc:
                    raise BuildError(f"FMU {spec.name}: {exc}") from None
            final = out_dir / f"{spec.name}.fmu"
            partial = out_dir / f".{spec.name}.fmu.partial"
            _postprocess(built, partial, spec, binary)
            os.replace(partial, final)
            results.append(final)
    return results


def _postprocess(src: Path, dst: Path, spec: FmuSpec, binary: Path) -> None:
    """Write the finished FMU: pythonfmu3's model description and Python files, and
    the project's own binary with its bridge, run-time configuration and sources in
    place of pythonfmu3's binaries and C++ sources."""
    with zipfile.ZipFile(src) as zin:
        xml = zin.read("modelDescription.xml")
        root = ET.fromstring(xml)
        token = root.get("instantiationToken")
        cs = root.find("CoSimulation")
        if not token or cs is None or cs.get("modelIdentifier") != spec.name:
            raise BuildError(f"FMU {spec.name}: the model description has no "
                             f"instantiationToken or no CoSimulation {spec.name!r}")
        module = zin.read("resources/slavemodule.txt").decode("utf-8").strip()
        with zipfile.ZipFile(dst, "w", compression=zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                if info.is_dir() or info.filename.startswith(("binaries/", "sources/")):
                    continue
                zout.writestr(info.filename, zin.read(info), compress_type=zipfile.ZIP_DEFLATED)
            zout.write(binary, f"binaries/{fmu_binary.FMI3_PLATFORM}/{spec.name}.so")
            zout.write(fmu_binary.FMI3_BRIDGE_SOURCE,
                       f"resources/{fmu_binary.FMI3_BRIDGE_MODULE}.py")
            zout.write(fmu_binary.BRIDGE_COMMON_SOURCE,
                       f"resources/{fmu_binary.BRIDGE_COMMON_MODULE}.py")
            zout.writestr(f"resources/{fmu_binary.RUNTIME_CONFIG}",
                          fmu_binary.runtime_config(token, module))
            for name in (*fmu_binary.FMI3_SOURCES, *fmu_binary.HEADERS):
                zout.write(fmu_binary.NATIVE / name, f"sources/{name}")
