"""The import rules between the project's folders, read from every module's imports (ast).

- ``guidance_fmu/`` imports only the standard library and itself;
- ``plant_models/`` nothing of ``cosim``, ``fmus`` or ``guidance_fmu``;
- ``fmus/`` nothing of ``cosim``;
- the cosim core (the modules directly in ``cosim/``) nothing of the wings
  (``cosim.campaigns``, ``cosim.interop``), except ``cosim/cli.py``, which registers
  the wings' commands;
- a wing imports the core, never another wing;
- nothing installed imports ``tools``;
- no module reads another module's private names (``from x import _y``, ``x._y``).
"""

from __future__ import annotations

import ast
import math
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
WINGS = ("cosim.campaigns", "cosim.interop")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``path``; ``from X import y``
    counts as ``X.y`` too, so that ``from cosim import interop`` is seen."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = _module_name(path)
    if path.name != "__init__.py":
        package = package.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
            out += [(node.lineno, f"{mod}.{a.name}") for a in node.names if a.name != "*"]
    return out


def _modules(folder: str) -> list[Path]:
    return sorted((REPO / folder).rglob("*.py"))


def _under(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def _offences(folder: str, bad) -> list[str]:
    return [f"{p.relative_to(REPO)}:{line} imports {name}"
            for p in _modules(folder) for line, name in _imports(p) if bad(p, name)]


def test_guidance_fmu_imports_only_the_standard_library_and_itself():
    def bad(path, name):
        top = name.split(".")[0]
        return top != "guidance_fmu" and top not in sys.stdlib_module_names \
            and top != "__future__"
    offences = _offences("guidance_fmu", bad)
    assert not offences, "guidance_fmu/ must import only the standard library and itself: " \
        + "; ".join(offences)


def test_plant_models_import_nothing_of_cosim_fmus_or_guidance():
    offences = _offences("plant_models", lambda p, n: any(
        _under(n, pkg) for pkg in ("cosim", "fmus", "guidance_fmu")))
    assert not offences, "plant_models/ must not import cosim, fmus or guidance_fmu: " \
        + "; ".join(offences)


def test_fmus_import_nothing_of_cosim():
    offences = _offences("fmus", lambda p, n: _under(n, "cosim"))
    assert not offences, "fmus/ must not import cosim: " + "; ".join(offences)


def test_the_cosim_core_imports_no_wing_except_the_cli_registering_commands():
    core = [p for p in sorted((REPO / "cosim").glob("*.py")) if p.name != "cli.py"]
    offences = [f"{p.relative_to(REPO)}:{line} imports {name}" for p in core
                for line, name in _imports(p) if any(_under(name, w) for w in WINGS)]
    assert not offences, "the cosim core must not import cosim.campaigns or cosim.interop " \
        "(only cosim/cli.py registers their commands): " + "; ".join(offences)


def test_a_wing_imports_the_core_but_no_other_wing():
    offences = []
    for wing in WINGS:
        others = [w for w in WINGS if w != wing]
        offences += _offences(wing.replace(".", "/"),
                              lambda p, n: any(_under(n, w) for w in others))
    assert not offences, "a wing must not import another wing: " + "; ".join(offences)


def test_nothing_installed_imports_tools():
    offences = []
    for folder in ("guidance_fmu", "plant_models", "cosim", "fmus"):
        offences += _offences(folder, lambda p, n: _under(n, "tools"))
    assert not offences, "tools/ is not installed; nothing installed may import it: " \
        + "; ".join(offences)


PROJECT = ("cosim", "fmus", "guidance_fmu", "plant_models")


def _resolved(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    package = module if is_package else module.rpartition(".")[0]
    if not node.level:
        return node.module or ""
    base = package.split(".")
    base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
    return ".".join(base + ([node.module] if node.module else []))


def _private_reads(source: str, module: str, is_package: bool = False) -> list[str]:
    """Where ``source`` (the text of ``module``) reads a private name (one leading
    underscore) of another project module: imported by name, or as an attribute of an
    imported project module."""
    def private(name: str) -> bool:
        return name.startswith("_") and not name.startswith("__")

    def of_project(mod: str) -> bool:
        return any(_under(mod, p) for p in PROJECT)
    tree = ast.parse(source, module)
    modules, out = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and \
                of_project(mod := _resolved(node, module, is_package)):
            for a in node.names:
                if private(a.name) and mod != module:
                    out.append(f"{module}:{node.lineno} from {mod} import {a.name}")
                modules.add(a.asname or a.name)
        elif isinstance(node, ast.Import):
            modules.update(a.asname or a.name.split(".")[0] for a in node.names
                           if of_project(a.name))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                and node.value.id in modules and private(node.attr):
            out.append(f"{module}:{node.lineno} {node.value.id}.{node.attr}")
    return out


def test_no_module_reads_another_modules_private_names():
    offences = [o for folder in PROJECT + ("tools",) for path in _modules(folder)
                for o in _private_reads(path.read_text(encoding="utf-8"), _module_name(path),
                                        path.name == "__init__.py")]
    assert not offences, "a private name is its module's own; make it public or move " \
        "the code: " + "; ".join(offences)


def test_the_private_name_reader_sees_both_forms():
    source = ("from ..report import _save, atomic_file\nfrom .. import scenario as s\n"
              "from . import _own\nx = s._SCHEMA + s.schema() + s.__name__\n")
    assert [o.split(" ", 1)[1] for o in _private_reads(source, "cosim.campaigns.probe")] == [
        "from cosim.report import _save", "from cosim.campaigns import _own", "s._SCHEMA"]


def test_the_import_reader_sees_relative_and_from_imports(tmp_path):
    """The rules' reader resolves relative imports against the module's package."""
    pkg = REPO / "cosim" / "campaigns" / "runner.py"
    names = {n for _, n in _imports(pkg)}
    assert "cosim.report" in names and "cosim.master.Master" in names


# ------------------------------------------- scenario keys against their declarations
def test_each_guidance_key_has_the_unit_and_range_of_the_parameter_it_sets():
    from cosim import scenario
    from guidance_fmu import PARAMETERS

    specs = {p.name: p for p in PARAMETERS}
    keys = scenario.schema()["guidance"]
    assert set(scenario.GUIDANCE_KEYS.values()) == set(specs), "a parameter without a key"
    assert set(scenario.GUIDANCE_KEYS) == set(keys)
    for key, name in scenario.GUIDANCE_KEYS.items():
        spec, k = specs[name], keys[key]
        if key == "turnback":          # true / false: the law's 0 / 1
            assert (spec.minimum, spec.maximum) == (0.0, 1.0)
            continue
        unit, factor = scenario.key_unit(key)
        assert unit == spec.unit, f"{key} is in {unit}, {name} is declared in {spec.unit}"
        assert k.factor == factor and k.low_open == (not spec.min_inclusive), key
        for bound, declared in ((k.low, spec.minimum), (k.high, spec.maximum)):
            assert math.isclose(bound * factor, declared, rel_tol=1e-5, abs_tol=1e-12), \
                (key, bound * factor, declared)
        assert spec.minimum <= k.low * factor and k.high * factor <= spec.maximum, key


def test_each_aircraft_key_has_the_unit_the_aircraft_fmus_declare(fmus):
    from cosim import aircraft_fmu, scenario

    declared = {}
    for name in ("JSBSimAircraft", "PointMassAircraft"):
        declared.update({v.name: v.unit for v in fmus[name].md.modelVariables
                         if v.causality == "parameter" and v.type == "Real"})
    keys = scenario.schema()["receiver"]
    for port, (si_unit, key) in aircraft_fmu.PARAMETER_PORTS.items():
        unit, factor = scenario.key_unit(key)
        assert unit == si_unit == declared[port], (key, unit, port, declared[port])
        assert keys[key].factor == factor, key
