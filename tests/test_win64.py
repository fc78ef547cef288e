"""The FMUs' Windows side (win64), run under Wine on this Linux machine.

``make_self_contained_all(..., platforms=("linux64", "win64"))`` adds to every FMU a
mingw-w64 build of its binary and CPython's Windows embeddable runtime.  Here the
tests' own native hosts (``tests/native/fmi2_host.c``, ``fmi3_host.c``: no Python in
them), cross-compiled for Windows, load those binaries with LoadLibrary under Wine
and run the same plans as the Linux tests: every output must equal the Linux run's
to the bit.  The tools come from Debian packages (``.ci/run`` installs them); where
they cannot be had the tests are skipped saying which, except where
``RENDEZVOUS_REQUIRE_WINE=1`` (CI) makes that a failure.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import time
import zipfile
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.validation import validate_fmu

import wine_support
from fmu_support import FMU_NAMES
from fmus import runtime_bundle, runtime_windows
from test_native_host import H, INPUTS, STEPS, _binary, _fmpy_run, system_plan
from test_self_contained import JSBSIM_STEPS, MAX_JSBSIM_BYTES, MAX_PURE_BYTES, _plan_one

NATIVE = Path(__file__).parent / "native"
FMI3_NAME = wine_support.FMI3_NAME
#: What win64 may add to an FMU: the Windows runtime (DLL, trimmed standard library,
#: extension modules) and binary; the 6-DOF FMU's also jsbsim's Windows files.
MAX_WIN64_PURE_BYTES = 8 * 1024 * 1024
MAX_WIN64_JSBSIM_BYTES = 12 * 1024 * 1024
#: The FMUs whose Windows run is not bit-identical, and the bound on the difference
#: (relative to each output's largest magnitude): the datalink's noise goes through
#: the C library's log/cos (Windows' UCRT against glibc, one unit in the last place).
#: The 6-DOF FMU's floor is the C library's too: jsbsim alone (no FMU) gives the FMU's
#: rows on each side, its trim ends a few units in the last place apart (the UCRT's
#: sin/cos/atan2/pow round some results the other way from glibc's), the autopilot
#: keeps the states that close (airspeed within 1.2e-15), and ``accel``, the airspeed's
#: change over one 0.0125 s step, magnifies that ~2e4 times: 2.6e-11 measured under
#: Wine 8.0 (``turn_rate`` 2.5e-12, the others <= 3.4e-13), the same runs each time.
#: The bound is that times four.
BOUNDS = {"Datalink": 1e-12, "JSBSimAircraft": 1e-10}
#: The Fig. 2 system is flown 60 s at the scenario's step.
SYSTEM_SECONDS = 60.0
wine_program, windows_path, windows_uri = (wine_support.wine_program, wine_support.windows_path,
                                           wine_support.windows_uri)


MISSING = wine_support.missing()
if MISSING and os.environ.get("RENDEZVOUS_REQUIRE_WINE") == "1":
    raise RuntimeError(MISSING)
needs_wine = pytest.mark.skipif(bool(MISSING), reason=MISSING)


@pytest.fixture(scope="module")
def wine(tmp_path_factory):
    """The environment of a Wine prefix of this session's own, set up once."""
    root = tmp_path_factory.mktemp("wine")
    env = {"WINEPREFIX": str(root / "prefix"), "WINEDEBUG": "-all", "HOME": str(root),
           "PATH": "/usr/bin:/bin", "WINEDLLOVERRIDES": "mscoree,mshtml="}
    t0 = time.perf_counter()
    subprocess.run([wine_program(), "wineboot", "-i"], env=env, capture_output=True,
                   timeout=300, check=True)
    print(f"\nWine prefix set up in {time.perf_counter() - t0:.1f} s")
    yield env
    # the prefix's server and its service processes end now, not some seconds later
    subprocess.run([str(Path(wine_program()).parent / "wineserver"), "-k"], env=env,
                   capture_output=True, timeout=60)


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    """The FMI 2.0 and 3.0 C hosts, compiled for Windows: {2: exe, 3: exe}."""
    out = tmp_path_factory.mktemp("win_hosts")
    made = {}
    for fmi in (2, 3):
        exe = out / f"fmi{fmi}_host.exe"
        subprocess.run([runtime_windows.CROSS_CC, "-O1", "-D__USE_MINGW_ANSI_STDIO=1", "-o",
                        str(exe), str(NATIVE / f"fmi{fmi}_host.c")], check=True)
        imported = runtime_windows.imports(exe)
        assert not any("python" in d.lower() for d in imported), imported
        made[fmi] = exe
    return made


@pytest.fixture(scope="module")
def win_fmus(sc_fmus):
    """The session's self-contained FMUs (conftest's ``sc_fmus``), which carry win64 here."""
    assert all((Path(f.dir) / "resources" / runtime_windows.HOME).is_dir()
               for n, f in sc_fmus.items() if not n.endswith(":ordinary"))
    return sc_fmus


def _dll(binary: str) -> Path:
    """The win64 DLL beside the Linux binary ``binary`` of an unpacked FMU."""
    path = Path(binary)
    return path.parents[1] / runtime_windows.PLATFORM[2] / (path.stem + ".dll")


def windows_plan(plan):
    """A Linux host plan with each instance's binary and resources as Windows sees
    them (the same unpacked FMUs)."""
    out = []
    for line in plan:
        if line[0] == "instance":
            resources = Path(line[2]).parents[2] / "resources"
            line = [*line[:2], windows_path(_dll(line[2])), line[3], windows_uri(resources)]
        out.append(line)
    return out


def run_wine(wine, exe, args, tmp_path):
    """``exe`` under Wine: (process, stdout).  Its standard input is a pipe: a Windows
    Python under Wine cannot set up its standard streams on a file or terminal."""
    proc = subprocess.run([wine_program(), str(exe), *args], env=wine, cwd=tmp_path,
                          stdin=subprocess.PIPE, capture_output=True, timeout=600)
    return proc, proc.stdout.decode("utf-8", "replace")


def run_plan(wine, exe, plan, tmp_path):
    path = tmp_path / "plan.tsv"
    path.write_text("\n".join("\t".join(str(x) for x in line) for line in plan) + "\n")
    proc, out = run_wine(wine, exe, [windows_path(path)], tmp_path)
    rows = [[float(x) for x in line.split("\t")[1:]]
            for line in out.splitlines() if line.startswith("row")]
    return proc, rows, out + proc.stderr.decode("utf-8", "replace")[-2000:]


def assert_equal_rows(rows, reference, bound=1e-12):
    """Equal to the bit; else (a binary of a package compiled by another compiler, as
    jsbsim's Windows wheel) the largest difference, relative to the largest magnitude
    of its output over the run, reported and bounded by 1e-12."""
    assert len(rows) == len(reference) and all(len(a) == len(b) for a, b in zip(rows, reference))
    if rows == reference:
        return 0.0
    worst, where = 0.0, None
    for j in range(len(rows[0])):
        scale = max(max(abs(r[j]) for r in rows), max(abs(r[j]) for r in reference))
        diff = max(abs(a[j] - b[j]) for a, b in zip(rows, reference))
        first = next(n for n, (a, b) in enumerate(zip(rows, reference)) if a[j] != b[j]) \
            if diff else None
        if (diff / scale if scale else diff) > worst:
            worst, where = diff / scale if scale else diff, (j, first)
    print(f"\nlargest difference from the Linux run, relative to the output's scale: "
          f"{worst:.3g} (column {where[0]}, first differing row {where[1]})")
    assert worst <= bound
    return worst


# ------------------------------------------------------------------ under Wine
@needs_wine
@pytest.mark.parametrize("name", FMU_NAMES)
def test_each_fmu_runs_under_wine_as_on_linux(fmus, win_fmus, wine, hosts, tmp_path, name):
    """Each FMU's win64 binary in the Windows C host: the Linux run's rows (the
    6-DOF FMU flown 10 s)."""
    steps = JSBSIM_STEPS if name == "JSBSimAircraft" else STEPS
    plan = windows_plan(_plan_one(win_fmus[name], name, steps))
    if name == "WindField":   # unpacked where the path has spaces: %20 in its URI
        moved = tmp_path / "a folder with spaces"
        shutil.copytree(win_fmus[name].dir, moved)
        plan[0][2] = windows_path(moved / "binaries" / "win64" / f"{name}.dll")
        plan[0][4] = windows_uri(moved / "resources")
        assert "%20" in plan[0][4]
    proc, rows, text = run_plan(wine, hosts[2], plan, tmp_path)
    assert proc.returncode == 0, text[-3000:]
    assert len(rows) == steps + 1 and all(math.isfinite(v) for r in rows for v in r)
    worst = assert_equal_rows(rows, _fmpy_run(fmus[name], INPUTS[name], steps, H),
                              BOUNDS.get(name, 1e-12))
    if name not in BOUNDS:   # the project's own code on CPython's arithmetic: to the bit
        assert worst == 0.0


@needs_wine
def test_fig2_system_under_wine_equals_the_linux_run(win_fmus, wine, hosts, tmp_path):
    """The Fig. 2 system (point mass: six instances of four FMUs, one bundled Windows
    interpreter) flown 60 s under Wine: every recorded value that of the same plan
    run by the Linux C host on the Linux binaries."""
    from cosim import scenario, system
    from test_self_contained import HOST_SOURCE

    case = scenario.load("fig2").case
    fmu_dir = Path(win_fmus["WindField"].path).parent
    columns = {name: None for name in system.recorded(case)}
    plan, recorded = system_plan(case, fmu_dir, win_fmus, columns)
    plan.append(["run", case.step, round(SYSTEM_SECONDS / case.step)])
    linux_host = tmp_path / "fmi2_host"
    subprocess.run([shutil.which("cc") or shutil.which("gcc"), "-O1", "-o", str(linux_host),
                    str(HOST_SOURCE), "-ldl"], check=True)
    (tmp_path / "linux").mkdir()
    (tmp_path / "linux" / "plan.tsv").write_text(
        "\n".join("\t".join(str(x) for x in line) for line in plan) + "\n")
    linux = subprocess.run([str(linux_host), str(tmp_path / "linux" / "plan.tsv")],
                           capture_output=True, text=True, env={}, timeout=600)
    assert linux.returncode == 0, linux.stdout[-3000:]
    reference = [[float(x) for x in line.split("\t")[1:]]
                 for line in linux.stdout.splitlines() if line.startswith("row")]
    assert any(r.startswith("guidance.") for r in recorded)
    proc, rows, text = run_plan(wine, hosts[2], windows_plan(plan), tmp_path)
    assert proc.returncode == 0, text[-3000:]
    assert len(rows) == round(SYSTEM_SECONDS / case.step) + 1
    assert_equal_rows(rows, reference)


@needs_wine
def test_the_fmi3_fmu_runs_under_wine_as_on_linux(win_fmus, wine, hosts, tmp_path):
    """The FMI 3.0 guidance FMU's x86_64-windows binary in the Windows FMI 3.0 host:
    the rows of its ordinary build in the Linux FMI 3.0 host."""
    from test_self_contained import HOST3_SOURCE

    sc, ordinary = win_fmus[FMI3_NAME], win_fmus[FMI3_NAME + ":ordinary"]
    md = sc.md
    vr = {v.name: v.valueReference for v in md.modelVariables}
    floats = ",".join(str(v.valueReference) for v in md.modelVariables
                      if v.causality == "output" and v.type == "Float64")
    ints = ",".join(str(v.valueReference) for v in md.modelVariables
                    if v.causality == "output" and v.type == "Int32")
    tail = [repr(H), "40", floats, ints,
            *(f"{vr[n]}={v!r}" for n, v in INPUTS["RendezvousGuidance"].items())]
    linux_host = tmp_path / "fmi3_host"
    subprocess.run([shutil.which("cc") or shutil.which("gcc"), "-O1", "-o", str(linux_host),
                    str(HOST3_SOURCE), "-ldl"], check=True)
    linux = subprocess.run(
        [str(linux_host), str(Path(ordinary.dir) / "binaries" / "x86_64-linux" /
                              f"{FMI3_NAME}.so"), md.guid,
         str(Path(ordinary.dir) / "resources") + "/", *tail],
        capture_output=True, text=True, env={}, timeout=300)
    assert linux.returncode == 0, linux.stdout[-3000:]
    dll = Path(sc.dir) / "binaries" / runtime_windows.PLATFORM[3] / f"{FMI3_NAME}.dll"
    proc, out = run_wine(wine, hosts[3], [windows_path(dll), md.guid,
                                          windows_path(Path(sc.dir) / "resources") + "\\",
                                          *tail], tmp_path)
    assert proc.returncode == 0, out[-3000:] + proc.stderr.decode()[-2000:]
    rows = [line for line in out.splitlines() if line.startswith("row")]
    assert len(rows) == 40 and rows == [line for line in linux.stdout.splitlines()
                                        if line.startswith("row")]


@needs_wine
def test_a_win64_fmu_whose_runtime_cannot_load_says_why(win_fmus, wine, hosts, tmp_path):
    """Its python3X.dll damaged: a NULL instance with the loader's reason and what the
    Windows machine must have, never a crash of the host."""
    fmu = win_fmus["WindField"]
    moved = tmp_path / "fmu"
    shutil.copytree(fmu.dir, moved)
    (moved / "resources" / runtime_windows.HOME / runtime_windows.DLL).write_bytes(b"MZ bad")
    plan = windows_plan(_plan_one(fmu, "WindField"))
    plan[0][2] = windows_path(moved / "binaries" / "win64" / "WindField.dll")
    plan[0][4] = windows_uri(moved / "resources")
    proc, rows, text = run_plan(wine, hosts[2], plan, tmp_path)
    assert proc.returncode == 2 and rows == [], text[-3000:]
    assert "this self-contained FMU's own Python runtime cannot be loaded" in text
    assert runtime_windows.DLL in text and "Universal C Runtime" in text


# ------------------------------------------------------------- what is carried
@needs_wine
@pytest.mark.parametrize("name", (*FMU_NAMES, FMI3_NAME))
def test_the_win64_binary_imports_only_system_dlls(win_fmus, name):
    """``objdump -p``: the FMU's DLL imports Windows system DLLs only (no Python,
    no mingw runtime DLL), and the bundled runtime's DLLs and extension modules
    import only each other and the system's."""
    fmu = win_fmus[name]
    fmi = 3 if name == FMI3_NAME else 2
    dll = Path(fmu.dir) / "binaries" / runtime_windows.PLATFORM[fmi] / f"{name}.dll"
    imported = runtime_windows.imports(dll)
    assert imported and all(runtime_windows.is_system_dll(d) for d in imported), imported
    # it exports what the Linux binary exports (the FMI functions), nothing of its own
    linux = next((Path(fmu.dir) / "binaries").glob(f"*linux*/{name}.so"))
    dump = subprocess.run([runtime_windows.CROSS_OBJDUMP, "-p", str(dll)], capture_output=True,
                          text=True, check=True).stdout
    table = dump.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
    exported = sorted(line.split("]", 1)[1].strip() for line in table.splitlines() if "]" in line)
    assert exported == list(runtime_windows.exported_names(linux.read_bytes()))
    assert exported and all(e.startswith(f"fmi{fmi}") for e in exported)
    home = Path(fmu.dir) / "resources" / runtime_windows.HOME
    bundled = {p.name.lower() for p in home.iterdir()}
    for part in [*home.glob("*.dll"), *home.glob("*.pyd")]:
        for d in runtime_windows.imports(part):
            assert runtime_windows.is_system_dll(d) or d.lower() in bundled, (part.name, d)


@needs_wine
@pytest.mark.parametrize("name", (*FMU_NAMES, FMI3_NAME))
def test_every_fmu_validates_with_both_platforms_within_its_size(fmus, win_fmus, name):
    fmu = win_fmus[name]
    fmi = 3 if name == FMI3_NAME else 2
    assert validate_fmu(str(fmu.path)) == []
    with zipfile.ZipFile(fmu.path) as z:
        names = set(z.namelist())
        win = sum(i.compress_size for i in z.infolist()
                  if i.filename.startswith((f"binaries/{runtime_windows.PLATFORM[fmi]}/",
                                            f"resources/{runtime_windows.HOME}/")))
    linux_dir = "x86_64-linux" if fmi == 3 else "linux64"
    assert {f"binaries/{linux_dir}/{name}.so",
            f"binaries/{runtime_windows.PLATFORM[fmi]}/{name}.dll"} <= names
    size = fmu.path.stat().st_size
    jsbsim = name == "JSBSimAircraft"
    assert win <= (MAX_WIN64_JSBSIM_BYTES if jsbsim else MAX_WIN64_PURE_BYTES)
    assert size <= (MAX_JSBSIM_BYTES if jsbsim else MAX_PURE_BYTES) + \
        (MAX_WIN64_JSBSIM_BYTES if jsbsim else MAX_WIN64_PURE_BYTES)
    print(f"\n{name}: {size / 2**20:.1f} MiB with win64 ({win / 2**20:.1f} MiB of it)")


# ------------------------------------------------------------ the build's checks
def test_a_missing_cross_compiler_names_the_packages(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(runtime_windows.WindowsPartError) as err:
        runtime_windows.cross_compiler()
    assert "gcc-mingw-w64-x86-64" in str(err.value) and "apt-get install" in str(err.value)


@needs_wine
def test_a_runtime_dll_without_the_psf_signature_is_refused():
    files = runtime_windows.embeddable()
    dll = files[runtime_windows.DLL]
    assert "Python Software Foundation" in runtime_windows.check_signature("python.dll", dll)
    tampered = bytearray(dll)
    tampered[len(tampered) // 2] ^= 0xFF
    with pytest.raises(runtime_windows.WindowsPartError, match="not signed"):
        runtime_windows.check_signature("python.dll", bytes(tampered))
    unsigned = (Path(__file__).parent / "native" / "fmi2_host.c").read_bytes()
    with pytest.raises(runtime_windows.WindowsPartError, match="not signed"):
        runtime_windows.check_signature("python.dll", unsigned)


def test_platforms_are_checked():
    assert runtime_bundle.check_platforms(["linux64", "win64"]) == ("linux64", "win64")
    for bad in (["win64"], ["linux64", "win32"], []):
        with pytest.raises(runtime_bundle.BundleError, match="allowed: linux64, win64"):
            runtime_bundle.check_platforms(bad)


def test_the_build_command_says_win64_needs_self_contained(tmp_path):
    from click.testing import CliRunner

    from cosim import cli

    result = CliRunner().invoke(cli.main, ["build", "--fmus", str(tmp_path / "out"),
                                           "--platforms", "linux64,win64", "WindField"])
    assert result.exit_code != 0 and "add --self-contained" in result.output
    assert not (tmp_path / "out").exists()
    result = CliRunner().invoke(cli.main, ["build", "--fmus", str(tmp_path / "out"),
                                           "--self-contained", "--platforms", "win32"])
    assert result.exit_code != 0 and "allowed: linux64, win64" in result.output
