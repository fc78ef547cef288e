"""How an FMU's binary starts its Python in a host without Python: whatever the host's
environment holds (PYTHONHOME, PYTHONPATH, locale), the interpreter is configured
from the FMU's own library, with UTF-8 file names; a library of a Python too old, or
an installation that cannot start, is refused with a NULL instance and a logger
message naming what was found and what is needed, never by ending the host.

Every case runs the C test host ``tests/native/fmi2_host.c`` with a controlled
environment (``env -i`` and the variables of the case)."""

from __future__ import annotations

import glob
import math
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from fmus import binary as fmu_binary

NATIVE_TESTS = Path(__file__).parent / "native"
H, STEPS = 0.0125, 8
#: Other CPython installations on this machine (pyenv's), by version folder.
OTHER_PYTHONS = sorted(p for p in glob.glob("/root/.pyenv/versions/*")
                       if Path(p).resolve() != Path(sys.base_prefix).resolve())


def _cc():
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "a C compiler is needed to build FMUs; none found"
    return cc


def _plan(fmu, name="WindField"):
    inputs = {"WindField": {"north": 100.0, "east": -2000.0},
              "RendezvousGuidance": {"receiver_north": 3000.0, "receiver_east": -9000.0,
                                     "tanker_v_north": 204.0, "receiver_v_east": 220.0,
                                     "receiver_heading": math.pi / 2}}[name]
    binary = Path(fmu.dir) / "binaries" / "linux64" / f"{fmu.md.coSimulation.modelIdentifier}.so"
    plan = [["instance", "x", binary, fmu.md.guid, (Path(fmu.dir) / "resources").as_uri()]]
    plan += [["set", "x", "R", fmu.vr[k], repr(v)] for k, v in inputs.items()]
    plan += [["record", "x", "R", v.valueReference]
             for v in fmu.md.modelVariables if v.causality == "output" and v.type == "Real"]
    plan.append(["run", H, STEPS])
    return plan


def run_host(host, plan, tmp_path, env):
    path = tmp_path / "plan.tsv"
    path.write_text("\n".join("\t".join(str(x) for x in line) for line in plan) + "\n",
                    encoding="utf-8")
    proc = subprocess.run([str(host), str(path)], capture_output=True, env=env, timeout=300)
    out = proc.stdout.decode("utf-8", "replace")
    rows = [[float(x) for x in line.split("\t")[1:]]
            for line in out.splitlines() if line.startswith("row")]
    log = "\n".join(line for line in out.splitlines() if line.startswith("log"))
    return proc, rows, log, out + proc.stderr.decode("utf-8", "replace")


@pytest.fixture(scope="module")
def reference(fmus, host, tmp_path_factory):
    """Each FMU's rows in the host with an empty environment."""
    rows = {}
    for name in ("WindField", "RendezvousGuidance"):
        proc, r, _, text = run_host(host, _plan(fmus[name], name),
                                    tmp_path_factory.mktemp("ref"), env={})
        assert proc.returncode == 0, text[-3000:]
        assert len(r) == STEPS + 1 and all(math.isfinite(v) for row in r for v in row)
        rows[name] = r
    return rows


def _planted_home(root: Path) -> Path:
    """A folder that looks like a Python installation of this version whose standard
    library fails on import: used as PYTHONHOME or PYTHONPATH it would break any
    interpreter that took it."""
    lib = root / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    for pkg in (lib / "encodings", root / "path" / "encodings"):
        pkg.mkdir(parents=True)
        (pkg / "__init__.py").write_text("raise ImportError('planted encodings imported')\n")
    (lib / "os.py").write_text("raise ImportError('planted os imported')\n")
    (root / "path" / "json.py").write_text("raise ImportError('planted json imported')\n")
    return root


HOMES = ["/nonexistent", "/etc", "planted", *OTHER_PYTHONS]


@pytest.mark.parametrize("home", HOMES, ids=[Path(h).name or h for h in HOMES])
def test_the_hosts_pythonhome_cannot_break_the_fmu(fmus, host, reference, tmp_path, home):
    planted = _planted_home(tmp_path / "planted")
    if home == "planted":
        home = str(planted)
    env = {"PYTHONHOME": home, "PYTHONPATH": str(planted / "path"),
           "PYTHONSTARTUP": str(planted / "path" / "json.py")}
    proc, rows, log, text = run_host(host, _plan(fmus["WindField"]), tmp_path, env)
    assert proc.returncode == 0, text[-3000:]
    assert "planted" not in text
    assert rows == reference["WindField"]


def test_an_fmu_on_a_non_ascii_path_runs_without_a_locale(fmus, host, reference, tmp_path):
    """An empty environment (no LANG, LC_ALL: the C locale, ASCII) and the FMU unpacked
    under a folder named with non-ASCII letters."""
    fmu = fmus["RendezvousGuidance"]
    moved = tmp_path / "müller" / "Zürich ünd Ørsted"
    shutil.copytree(fmu.dir, moved)
    plan = _plan(fmu, "RendezvousGuidance")
    plan[0][2] = moved / "binaries" / "linux64" / plan[0][2].name
    plan[0][4] = (moved / "resources").as_uri()
    proc, rows, log, text = run_host(host, plan, tmp_path, env={})
    assert proc.returncode == 0, text[-3000:]
    assert rows == reference["RendezvousGuidance"]


@pytest.fixture(scope="module")
def fake_old_python(tmp_path_factory):
    """A shared library that answers Py_GetVersion as CPython 3.7.9 does (and has
    nothing else of the C API)."""
    d = tmp_path_factory.mktemp("fake_python")
    src = d / "fake.c"
    src.write_text('const char *Py_GetVersion(void) { return "3.7.9 (default, fake)"; }\n')
    lib = d / "libpython3.7m.so.1.0"
    subprocess.run([_cc(), "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    return lib


def _old_libraries():
    found = []
    for v in OTHER_PYTHONS:
        found += glob.glob(f"{v}/lib/libpython2.*.so.1.0") + glob.glob(f"{v}/lib/libpython3.[0-9]*.so.1.0")
    return [p for p in found if not any(f"python3.{m}" in Path(p).name for m in range(10, 20))]


@pytest.mark.parametrize("library", ["fake", *_old_libraries()],
                         ids=lambda p: Path(p).name)
def test_a_python_too_old_is_refused_naming_its_version(fmus, host, fake_old_python, tmp_path,
                                                        library):
    library = str(fake_old_python) if library == "fake" else library
    env = {"RENDEZVOUS_FMU_PYTHON_LIBRARY": library}
    proc, rows, log, text = run_host(host, _plan(fmus["WindField"]), tmp_path, env)
    assert proc.returncode == 2, text[-3000:]                  # a failure, not a signal
    assert "failed\tfmi2Instantiate\tx" in text
    version = "3.7.9" if library == str(fake_old_python) else Path(library).parents[1].name
    assert f"{library} is Python {version}, and this FMU needs CPython 3.10 or newer" in log
    assert "RENDEZVOUS_FMU_PYTHON_LIBRARY" in log and rows == []


def test_python_library_of_the_runtime_config_too_old_is_refused(fmus, host, fake_old_python,
                                                                 tmp_path):
    """The same through the FMU's own resources/rendezvous_runtime.cfg: no silent
    fallback to another Python."""
    fmu = fmus["WindField"]
    moved = tmp_path / "fmu"
    shutil.copytree(fmu.dir, moved)
    cfg = moved / "resources" / fmu_binary.RUNTIME_CONFIG
    lines = [f"python_library={fake_old_python}" if line.startswith("python_library=")
             else line for line in cfg.read_text().splitlines()]
    cfg.write_text("\n".join(lines) + "\n")
    plan = _plan(fmu)
    plan[0][2] = moved / "binaries" / "linux64" / plan[0][2].name
    plan[0][4] = (moved / "resources").as_uri()
    proc, rows, log, text = run_host(host, plan, tmp_path, env={})
    assert proc.returncode == 2, text[-3000:]
    assert "is Python 3.7.9, and this FMU needs CPython 3.10 or newer (it was built with " \
        f"{sys.version_info.major}.{sys.version_info.minor})" in log


def test_an_installation_that_cannot_start_is_a_clean_failure(fmus, host, tmp_path):
    """A libpython whose installation has no usable standard library: the interpreter's
    start-up error is reported through the logger and the host goes on to its end
    (exit 2, no signal, no abort)."""
    real = Path(fmu_binary.python_library())
    assert real.is_file(), "the test suite's Python has a shared libpython"
    broken = tmp_path / "broken"
    lib = broken / "lib"
    (lib / f"python{sys.version_info.major}.{sys.version_info.minor}").mkdir(parents=True)
    (lib / f"python{sys.version_info.major}.{sys.version_info.minor}" / "os.py").write_text("")
    shutil.copy2(real, lib / real.name)
    fmu = fmus["WindField"]
    plan = _plan(fmu)
    env = {"RENDEZVOUS_FMU_PYTHON_LIBRARY": str(lib / real.name)}
    proc, rows, log, text = run_host(host, plan, tmp_path, env)
    assert proc.returncode == 2, text[-3000:]
    failures = [line for line in log.splitlines() if "did not start" in line]
    assert len(failures) == 1, log
    assert "Its installation (standard library) must be complete" in failures[0]
    assert rows == []


def _include_dirs():
    dirs = {sysconfig.get_paths()["include"]}
    for v in OTHER_PYTHONS:
        dirs.update(glob.glob(f"{v}/include/python3.*"))
    return sorted(d for d in dirs if Path(d, "Python.h").is_file()
                  and int(Path(d).name.split(".")[1].rstrip("dmu") or 0) >= 10)


LAYOUT_PROBE = r"""
#include <Python.h>
#include <stdio.h>
#include "python_config_layout.h"
int main(void) {
    const RtConfigLayout *l = NULL;
    for (size_t i = 0; i < sizeof RT_CONFIG_LAYOUTS / sizeof RT_CONFIG_LAYOUTS[0]; ++i)
        if (RT_CONFIG_LAYOUTS[i].minor == PY_MINOR_VERSION) l = &RT_CONFIG_LAYOUTS[i];
    if (!l) { printf("no layout for 3.%d\n", PY_MINOR_VERSION); return 1; }
    printf("%zu %zu %zu %zu %zu %zu %zu %zu %zu %zu\n",
           l->size, l->home, l->program_name,
           sizeof(PyConfig), offsetof(PyConfig, home), offsetof(PyConfig, program_name),
           sizeof(PyPreConfig), offsetof(PyPreConfig, utf8_mode),
           offsetof(PyPreConfig, isolated), sizeof(PyStatus));
    return !(sizeof(PyConfig) <= RT_CONFIG_ROOM
             && sizeof(RtPyPreConfig) == sizeof(PyPreConfig)
             && offsetof(RtPyPreConfig, utf8_mode) == offsetof(PyPreConfig, utf8_mode)
             && offsetof(RtPyPreConfig, isolated) == offsetof(PyPreConfig, isolated)
             && offsetof(RtPyPreConfig, use_environment) == offsetof(PyPreConfig, use_environment)
             && sizeof(RtPyStatus) == sizeof(PyStatus)
             && offsetof(RtPyStatus, err_msg) == offsetof(PyStatus, err_msg));
}
"""


@pytest.mark.parametrize("include", _include_dirs(), ids=lambda d: Path(d).name)
def test_the_start_up_structures_match_cpythons_headers(tmp_path, include):
    src = tmp_path / "probe.c"
    src.write_text(LAYOUT_PROBE)
    exe = tmp_path / "probe"
    subprocess.run([_cc(), f"-I{include}", f"-I{fmu_binary.NATIVE}", "-o", str(exe), str(src)],
                   check=True)
    proc = subprocess.run([str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout
    size, home, program, real_size, real_home, real_program = map(int, proc.stdout.split()[:6])
    assert (size, home, program) == (real_size, real_home, real_program)
