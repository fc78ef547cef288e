"""Self-contained FMUs (``rendezvous build --self-contained``): each FMU carries its
own Python runtime and runs on a machine where no Python can be found.

The machine without Python is ``tests/sandbox.py``'s (a private mount namespace that
hides every CPython, libpython, site-packages folder and the checkout; an empty
environment).  There the C test host ``tests/native/fmi2_host.c`` (dlopen with
RTLD_NOW | RTLD_LOCAL) runs every pure-Python FMU and the whole Fig. 2 system; the
results are bit-identical to the same calls through fmpy on the FMUs of the
ordinary build (the same Python code on the same CPython version and C library,
so the same floating-point operations in the same order)."""

from __future__ import annotations

import math
import os
import shutil
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import extract, read_model_description

import sandbox
import wine_support
from fmu_support import FMU_NAMES, BuiltFmu, fmpy_env
from fmus import runtime_bundle, runtime_windows
from test_native_host import H, INPUTS, STEPS, TYPES, _binary, _fmpy_run

HOST_SOURCE = Path(__file__).parent / "native" / "fmi2_host.c"
#: The size the FMUs of pure Python (standard library only) must keep to; the 6-DOF
#: FMU's (it bundles jsbsim).
MAX_PURE_BYTES = 8 * 1024 * 1024
MAX_JSBSIM_BYTES = 25 * 1024 * 1024
#: The 6-DOF FMU alone is flown 10 s.
JSBSIM_STEPS = 800

pytestmark = pytest.mark.skipif(bool(sandbox.available()), reason=sandbox.available())


def _plan_one(fmu, name, steps=STEPS):
    plan = [["instance", "x", _binary(fmu), fmu.md.guid, (Path(fmu.dir) / "resources").as_uri()]]
    plan += [["set", "x", "R", fmu.vr[k], repr(v)] for k, v in INPUTS[name].items()]
    plan += [["record", "x", TYPES[v.type], v.valueReference]
             for v in fmu.md.modelVariables if v.causality == "output"]
    plan.append(["run", H, steps])
    return plan


def _run(host, plan, tmp_path, in_sandbox=True, env=None, cwd=None):
    path = tmp_path / "plan.tsv"
    path.write_text("\n".join("\t".join(str(x) for x in line) for line in plan) + "\n")
    if in_sandbox:
        proc = sandbox.run([host, path], cwd=cwd or tmp_path, keep=[tmp_path, host.parent])
    else:
        proc = subprocess.run([str(host), str(path)], capture_output=True, env=env or {},
                              cwd=cwd or tmp_path, timeout=600)
    out = proc.stdout.decode("utf-8", "replace")
    rows = [[float(x) for x in line.split("\t")[1:]]
            for line in out.splitlines() if line.startswith("row")]
    return proc, rows, out + proc.stderr.decode("utf-8", "replace")


@pytest.mark.parametrize("name", FMU_NAMES)
def test_a_self_contained_fmu_runs_where_there_is_no_python(fmus, sc_fmus, host, tmp_path,
                                                              name):
    fmu = sc_fmus[name]
    steps = JSBSIM_STEPS if name == "JSBSimAircraft" else STEPS
    proc, rows, text = _run(host, _plan_one(fmu, name, steps), tmp_path)
    assert proc.returncode == 0, text[-3000:]
    assert len(rows) == steps + 1 and all(math.isfinite(v) for r in rows for v in r)
    assert rows == _fmpy_run(fmus[name], INPUTS[name], steps, H)


def test_the_sandbox_has_no_python(tmp_path):
    """No python program, and every folder of Python on this machine (the checkout
    among them) empty there."""
    folders = [str(p) for p in sandbox.hidden_paths() if p.is_dir()]
    assert str(sandbox.CHECKOUT) in folders
    proc = sandbox.run(["sh", "-c", 'for p in python3 python; do command -v "$p"; done; '
                        'for d in "$@"; do ls -A "$d"; done', "sh", *folders], cwd=tmp_path)
    assert proc.returncode in (0, 1) and proc.stdout.decode().split() == [], proc.stdout


def test_the_ordinary_fmu_needs_a_python_the_sandbox_lacks(fmus, host, tmp_path):
    plan = _plan_one(fmus["WindField"], "WindField")
    proc, rows, text = _run(host, plan, tmp_path)
    assert proc.returncode == 2, text[-3000:]
    assert "no usable Python runtime" in text and rows == []


def test_the_host_environment_does_not_reach_the_bundled_python(fmus, sc_fmus, host,
                                                                tmp_path):
    """Outside the sandbox, with PYTHONHOME and PYTHONPATH pointing at a fake standard
    library and a fake module in the working directory: not imported, same rows."""
    fake = tmp_path / "fake"
    for d in (fake / "encodings", tmp_path / "cwd" / "encodings"):
        d.mkdir(parents=True)
        (d / "__init__.py").write_text("raise SystemExit('fake encodings imported')\n")
    for d in (fake, tmp_path / "cwd"):
        (d / "math.py").write_text("raise SystemExit('fake math imported')\n")
        (d / "json.py").write_text("raise SystemExit('fake json imported')\n")
    env = {"PYTHONHOME": str(fake), "PYTHONPATH": str(fake), "PYTHONSTARTUP": str(fake / "json.py"),
           "RENDEZVOUS_FMU_PYTHON_LIBRARY": "/nonexistent/libpython3.11.so.1.0"}
    name = "RendezvousGuidance"
    proc, rows, text = _run(host, _plan_one(sc_fmus[name], name), tmp_path, in_sandbox=False,
                            env=env, cwd=tmp_path / "cwd")
    assert proc.returncode == 0, text[-3000:]
    assert "fake" not in text
    assert rows == _fmpy_run(fmus[name], INPUTS[name], STEPS, H)


def test_fig2_system_of_self_contained_fmus_where_there_is_no_python(sc_fmus, host,
                                                                       tmp_path):
    """Six instances of four self-contained FMUs in one process without Python,
    sharing one bundled interpreter: every recorded value equal, to the bit, to
    the fmpy master's run of the ordinary FMUs (``rendezvous run``'s engine)."""
    from cosim import scenario, system
    from test_native_host import system_plan

    case = scenario.load("fig2").case
    fmu_dir = Path(sc_fmus["WindField"].path).parent
    reference = system.simulate_fmus(case, fmu_dir)
    assert reference.rendezvous and reference.error is None
    plan, recorded = system_plan(case, fmu_dir, sc_fmus, reference.columns)
    plan.append(["run", case.step, reference.steps])
    proc, rows, text = _run(host, plan, tmp_path)
    assert proc.returncode == 0, text[-3000:]
    assert len(rows) == reference.steps + 1
    for j, name in enumerate(recorded):
        assert [r[j] for r in rows] == reference.columns[name], name


@pytest.mark.parametrize("name", FMU_NAMES)
def test_what_a_self_contained_fmu_declares_and_carries(sc_fmus, name):
    fmu = sc_fmus[name]
    path = Path(fmu.path)
    budget = MAX_JSBSIM_BYTES if name == "JSBSimAircraft" else MAX_PURE_BYTES
    with zipfile.ZipFile(path) as z:   # the win64 part (when the session made it: test_win64)
        win = sum(i.compress_size for i in z.infolist() if i.filename.startswith(
            ("binaries/win64/", f"resources/{runtime_windows.HOME}/")))
    assert path.stat().st_size - win <= budget, path.stat().st_size
    assert stat.S_IMODE(path.stat().st_mode) == 0o644          # the umask's, not 0600
    md = read_model_description(str(path))
    assert md.coSimulation.needsExecutionTool is False
    folder = "documentation/licenses" if md.fmiVersion.startswith("3") else "documentation"
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        licence = z.read(f"{folder}/python-LICENSE.txt").decode()
        cfg = z.read("resources/rendezvous_runtime.cfg").decode()
    assert "PYTHON SOFTWARE FOUNDATION LICENSE" in licence
    if name == "JSBSimAircraft":
        assert f"{folder}/jsbsim-LICENSE.txt" in names
        aircraft = {n.split("/jsbsim/aircraft/")[1].split("/")[0] for n in names
                    if "/jsbsim/aircraft/" in n}
        assert aircraft == {"f16", "737"}                     # only what it flies
        site = f"resources/{runtime_bundle.SITE}/jsbsim/"
        assert {n[len(site):] for n in names if n.startswith(site) and n.endswith(".so")} \
            == {f"_jsbsim.cpython-3{m}-x86_64-linux-gnu.so" for m in runtime_bundle.host_minors()}
        assert f"resources/{runtime_bundle.PLACEHOLDER_DIR}/numpy/__init__.py" in names
        assert not any(n.startswith(f"resources/{runtime_bundle.SITE}/numpy") for n in names)
    assert not any(n.startswith("sources/") for n in names)
    assert f"resources/{runtime_bundle.LIBRARY}" in names
    # nothing of the building machine: no absolute path
    for line in cfg.splitlines():
        if "=" in line and not line.startswith("#"):
            assert not line.split("=", 1)[1].startswith("/"), line
    for p in (sys.prefix, sys.base_prefix, str(sandbox.CHECKOUT)):
        assert p not in cfg


INSTANTIATE_SCRIPT = """
import json, sys
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
messages = []
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(lambda e, i, s, c, m: messages.append(m.decode()))
md = read_model_description(sys.argv[1])
s = FMU2Slave(guid=md.guid, unzipDirectory=sys.argv[2],
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
try:
    s.instantiate(callbacks=cb, loggingOn=True)
    ok = True
except Exception:
    ok = False
print(json.dumps({"ok": ok, "messages": messages}))
"""


def _instantiate_in(python, fmu, cwd):
    proc = subprocess.run([str(python), "-I", "-c", INSTANTIATE_SCRIPT, str(fmu.path), fmu.dir],
                          capture_output=True, text=True, cwd=cwd, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    import json
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_the_ordinary_jsbsim_fmu_says_install_jsbsim_where_python_lacks_it(fmus, clean_python):
    """fmpy in a virtual environment with fmpy only (no jsbsim): the ordinary 6-DOF FMU
    fails to instantiate with a message that says what to install."""
    py, root = clean_python
    out = _instantiate_in(py, fmus["JSBSimAircraft"], root)
    assert not out["ok"]
    text = "\n".join(out["messages"])
    assert "The FMU needs the Python package 'jsbsim'" in text
    assert "install jsbsim into that Python (pip install jsbsim)" in text


#: Appended to FMPY_RUN_SCRIPT: which numpy and jsbsim the host process holds after the run.
MODULES_AFTER = """
import numpy as after
print(json.dumps({"same": after is REAL_NUMPY, "numpy": after.__file__,
                  "ndarray": hasattr(after, "ndarray"), "jsbsim": sys.modules["jsbsim"].__file__}))
"""


def test_a_self_contained_jsbsim_fmu_runs_in_a_python_host_without_jsbsim(sc_fmus, clean_python,
                                                                            rows_here, tmp_path):
    """fmpy in a virtual environment with fmpy only (no jsbsim), numpy (fmpy's)
    imported before the FMU is loaded: the FMU imports its own jsbsim, its numpy
    placeholder never takes the host's numpy's place, and the rows of 10 s equal
    fmpy's under this Python."""
    import json
    py, root = clean_python
    name = "JSBSimAircraft"
    fmu = sc_fmus[name]
    args = [str(fmu.path), fmu.dir, json.dumps(INPUTS[name]), str(HOST_STEPS), repr(H)]
    script = "import numpy\nREAL_NUMPY = numpy\n" + FMPY_RUN_SCRIPT + MODULES_AFTER
    proc = subprocess.run([str(py), "-I", "-c", script, *args], capture_output=True, text=True,
                          cwd=root, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    rows, modules = json.loads(lines[-2])[1], json.loads(lines[-1])
    assert modules["same"] and modules["ndarray"], modules
    assert modules["numpy"].startswith(str(Path(root).resolve())), modules   # the venv's
    assert modules["jsbsim"].startswith(str(Path(fmu.dir).resolve())), modules  # the FMU's
    _version, reference = rows_here(name)
    assert len(rows) == HOST_STEPS + 1 and rows == reference


def test_the_ordinary_fmus_are_written_with_the_umask_s_mode(fmus):
    mask = os.umask(0)
    os.umask(mask)
    assert {stat.S_IMODE(f.path.stat().st_mode) for f in fmus.values()} == {0o666 & ~mask}


def test_the_build_command_makes_self_contained_fmus(tmp_path):
    from click.testing import CliRunner

    from cosim import cli
    res = CliRunner().invoke(cli.main, ["build", "--self-contained", "--out", str(tmp_path),
                                        "WindField"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    md = read_model_description(str(tmp_path / "WindField.fmu"))
    assert md.coSimulation.needsExecutionTool is False
    with zipfile.ZipFile(tmp_path / "WindField.fmu") as z:
        assert f"resources/{runtime_bundle.LIBRARY}" in z.namelist()


# ------------------------------------------- Python hosts of other CPython versions
#: Other CPython versions on this machine to host the FMUs under fmpy (pyenv's).
OTHER_HOSTS = [p for p in (f"/root/.pyenv/versions/{v}/bin/python3" for v in ("3.12.1", "3.13.0"))
               if Path(p).is_file()]
#: fmpy_rows.py's text: run by other Pythons (fmpy only) and, with more code, by this one.
FMPY_RUN_SCRIPT = (Path(__file__).resolve().parent / "fmpy_rows.py").read_text()
#: 10 s of each FMU.
HOST_STEPS = 800


@pytest.fixture(scope="module", params=OTHER_HOSTS, ids=lambda p: Path(p).parents[1].name)
def other_host(request):
    """A virtual environment of another CPython version with fmpy only."""
    return fmpy_env(request.param)


def _fmpy_rows(python, fmu, name, cwd):
    import json
    proc = subprocess.run([str(python), "-I", "-c", FMPY_RUN_SCRIPT, str(fmu.path), fmu.dir,
                           json.dumps(INPUTS[name]), str(HOST_STEPS), repr(H)],
                          capture_output=True, text=True, cwd=cwd, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def rows_here(sc_fmus, tmp_path_factory):
    """name -> (version, rows) of fmpy under this Python on the self-contained FMU: the
    reference of every other host, run once per FMU."""
    made = {}

    def rows(name):
        if name not in made:
            made[name] = _fmpy_rows(sys.executable, sc_fmus[name], name,
                                    tmp_path_factory.mktemp(f"rows_here_{name}"))
        return made[name]
    return rows


@pytest.mark.parametrize("name", FMU_NAMES)
def test_self_contained_fmus_under_fmpy_of_another_python_equal_311(sc_fmus, other_host,
                                                                      rows_here, tmp_path, name):
    """fmpy under Python 3.12 and 3.13: the FMU runs on the host's interpreter (the
    6-DOF FMU with its own jsbsim, whose extension module it carries for each
    version), 10 s, every output bit-identical to fmpy under this Python (3.11)."""
    version, rows = _fmpy_rows(other_host, sc_fmus[name], name, tmp_path)
    here, reference = rows_here(name)
    assert version != here
    assert len(rows) == HOST_STEPS + 1 and rows == reference


# ------------------------------------------------------------------ FMI 3.0
HOST3_SOURCE = Path(__file__).parent / "native" / "fmi3_host.c"
FMI3_NAME = wine_support.FMI3_NAME


def test_the_fmi3_guidance_self_contained_runs_where_there_is_no_python(sc_fmus, host3,
                                                                         tmp_path):
    """The FMI 3.0 guidance FMU, self-contained, in the FMI 3.0 C host in the sandbox:
    the same rows as the ordinary FMU in the same host outside it."""
    ordinary = sc_fmus[FMI3_NAME + ":ordinary"].path
    sc = sc_fmus[FMI3_NAME].path
    exe = host3
    md = read_model_description(str(sc))
    assert md.coSimulation.needsExecutionTool is False
    vr = {v.name: v.valueReference for v in md.modelVariables}
    floats = [v.valueReference for v in md.modelVariables
              if v.causality == "output" and v.type == "Float64"]
    ints = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Int32"]

    def run(fmu, in_sandbox):
        unzipped = str(extract(str(fmu), unzipdir=str(tmp_path / f"{Path(fmu).stem}_x")))
        args = [exe, Path(unzipped) / "binaries" / "x86_64-linux" / f"{FMI3_NAME}.so",
                md.guid, str(Path(unzipped) / "resources") + "/", repr(H), "40",
                ",".join(map(str, floats)), ",".join(map(str, ints)),
                *(f"{vr[n]}={v!r}" for n, v in INPUTS["RendezvousGuidance"].items())]
        proc = sandbox.run(args, cwd=tmp_path, keep=[tmp_path]) if in_sandbox else \
            subprocess.run([str(a) for a in args], capture_output=True, env={}, timeout=300)
        out = proc.stdout.decode()
        assert proc.returncode == 0, out[-3000:] + proc.stderr.decode()[-2000:]
        return [line for line in out.splitlines() if line.startswith("row")]

    rows = run(sc, True)
    assert len(rows) == 40 and rows == run(ordinary, False)


def test_a_self_contained_fmu_whose_runtime_cannot_load_says_why(sc_fmus, host, tmp_path):
    """Its libpython damaged (as a machine whose C library is too old would refuse
    it): a NULL instance, the loader's reason and what the machine must have."""
    fmu = sc_fmus["WindField"]
    moved = tmp_path / "fmu"
    shutil.copytree(fmu.dir, moved)
    (moved / "resources" / runtime_bundle.LIBRARY).write_bytes(b"\x7fELF truncated")
    plan = _plan_one(fmu, "WindField")
    plan[0][2] = moved / "binaries" / "linux64" / Path(plan[0][2]).name
    plan[0][4] = (moved / "resources").as_uri()
    proc, rows, text = _run(host, plan, tmp_path)
    assert proc.returncode == 2, text[-3000:]
    assert "this self-contained FMU's own Python runtime cannot be loaded" in text
    assert runtime_bundle.LIBRARY in text and "GNU C library" in text and rows == []


def test_a_self_contained_fmu_in_a_python_it_carries_no_extension_for_says_so(sc_fmus,
                                                                               other_host,
                                                                               tmp_path):
    """The 6-DOF FMU without its jsbsim extension module for the host's Python version
    (as under a Python newer than the FMU knows): instantiate fails, and the message
    names the versions it carries and what to do."""
    fmu = sc_fmus["JSBSimAircraft"]
    moved = tmp_path / "fmu"
    shutil.copytree(fmu.dir, moved)
    version = subprocess.run([str(other_host), "-c", "import sys; print(sys.version_info[1])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    (moved / "resources" / runtime_bundle.SITE / "jsbsim"
     / f"_jsbsim.cpython-3{version}-x86_64-linux-gnu.so").unlink()
    out = _instantiate_in(other_host, BuiltFmu(fmu.path, str(moved)), tmp_path)
    text = "\n".join(out["messages"])
    assert not out["ok"]
    carried = ", ".join(f"3.{m}" for m in runtime_bundle.host_minors() if str(m) != version)
    assert f"this self-contained FMU carries jsbsim for CPython {carried}, and the Python " \
           f"running it is 3.{version}" in text, text[-2000:]
    assert "run it in a host of one of those versions, or in a host without Python" in text
    assert "pip install jsbsim" not in text


TWO_COPIES_SCRIPT = """
import json, shutil, sys
import jsbsim                      # the host's own, imported before the FMU's
host = jsbsim.__file__
copy = sys.argv[2] + "_copy"
shutil.copytree(sys.argv[2], copy)
out = []
for unzipped in (sys.argv[2], copy):
    sys.argv[2] = unzipped
    try:
        exec(compile(CODE, "run", "exec"), {"__name__": "__main__"})
        out.append("ran")
    except Exception as exc:
        out.append(type(exc).__name__)
print(json.dumps({"host": host, "after": sys.modules["jsbsim"].__file__, "out": out}))
"""


def _two_copies(python, fmu, cwd):
    import json
    name = "JSBSimAircraft"
    code = FMPY_RUN_SCRIPT.replace("print(json.dumps(", "(json.dumps(")
    script = f"CODE = {code!r}\n" + TWO_COPIES_SCRIPT
    args = [str(fmu.path), fmu.dir, json.dumps(INPUTS[name]), "40", repr(H)]
    proc = subprocess.run([str(python), "-I", "-c", script, *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stderr


def test_two_copies_of_the_jsbsim_fmu_in_a_host_that_imported_the_same_jsbsim(sc_fmus, tmp_path):
    """This Python has jsbsim installed (the release the FMU was built from) and has
    imported it: two unpacked copies of the self-contained 6-DOF FMU both run with it
    (the same files); the host's module stays in place."""
    fmu = sc_fmus["JSBSimAircraft"]
    shutil.copytree(fmu.dir, tmp_path / "fmu")
    out, err = _two_copies(sys.executable, BuiltFmu(fmu.path, str(tmp_path / "fmu")), tmp_path)
    assert out["out"] == ["ran", "ran"], err[-3000:]
    assert out["after"] == out["host"]


def test_a_host_that_imported_another_jsbsim_is_told_why_the_fmu_cannot_run(sc_fmus, tmp_path):
    fmu = sc_fmus["JSBSimAircraft"]
    shutil.copytree(fmu.dir, tmp_path / "fmu")
    other = tmp_path / "other"
    (other / "jsbsim").mkdir(parents=True)
    (other / "jsbsim" / "__init__.py").write_text("__version__ = '0.0'\n")
    code = (f"import sys; sys.path.insert(0, {str(other)!r}); import jsbsim\n"
            + INSTANTIATE_SCRIPT)
    proc = subprocess.run([sys.executable, "-I", "-c", code, str(fmu.path), str(tmp_path / "fmu")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    import json
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    text = "\n".join(out["messages"])
    assert not out["ok"]
    assert "this process has already imported another build of the package 'jsbsim'" in text
    assert "run the FMU in a process that has not imported jsbsim, or in a host without " \
           "Python" in text
