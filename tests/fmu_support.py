"""Helpers shared by the FMU test modules (imported as ``fmu_support``; the
fixtures that use them live in ``conftest.py``).

* :class:`BuiltFmu`: a built and unzipped FMU with its model description;
* :class:`Instance`: an fmpy ``FMU2Slave`` with a capturing logger and
  name-based access, for the in-process tests;
* :data:`RUNNER` and :func:`run_actions`: a script that replays a list of FMI
  calls in a separate Python process, for the cases that could crash a host
  and for the run in a clean environment;
* :func:`fmpy_env`: a virtual environment of a given interpreter with fmpy and
  nothing of the project, kept in the user's cache folder.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

from fmpy import read_model_description

from fmus.build import versioned_name
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

#: Every FMU the project builds (fmus.build.FMU_SPECS names).
FMU_NAMES = ("PointMassAircraft", "WindField", "FlightPlan", "RendezvousGuidance",
             "JSBSimAircraft", "Datalink")
#: Their FMI 3.0 builds (fmus.build.versioned_name(name, 3)), by FMI 2.0 name.
FMI3_NAMES = {n: versioned_name(n, 3) for n in FMU_NAMES}
#: Both builds of every FMU: what the session's ``fmus`` fixture holds.
ALL_FMU_NAMES = FMU_NAMES + tuple(FMI3_NAMES.values())
FMI_DISCARD = 2
FMI_ERROR = 3
#: The aircraft ports both aircraft FMUs declare: name -> (causality, unit).
POINT_MASS_PORTS = {
    "heading_rate_cmd": ("input", "rad/s"), "acceleration_cmd": ("input", "m/s2"),
    "wind_north": ("input", "m/s"), "wind_east": ("input", "m/s"),
    "north": ("output", "m"), "east": ("output", "m"), "v_north": ("output", "m/s"),
    "v_east": ("output", "m/s"), "heading": ("output", "rad"), "airspeed": ("output", "m/s"),
    "groundspeed": ("output", "m/s"), "turn_rate": ("output", "rad/s"),
    "accel": ("output", "m/s2"),
}


def sigint_default():
    """``preexec_fn`` for a child that a test sends SIGINT to: Ctrl-C at its default
    disposition, so that Python installs its KeyboardInterrupt handler even when this
    process was started with SIGINT ignored (a background job of a shell, nohup)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def wait_for_a_case_row(proc, csv_path: Path, seconds: float) -> None:
    """Wait until the sweep ``proc`` has written its first row into ``csv_path``
    (header and one row), it has ended, or ``seconds`` have passed."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and proc.poll() is None:
        if csv_path.exists() and len(csv_path.read_text().splitlines()) >= 2:
            return
        time.sleep(0.05)


def interrupt_once_simulated(args: list, seconds: float) -> tuple[int, str, str]:
    """Run ``python -m cosim.cli ARGS`` in its own process, send it SIGINT once its
    progress bar (tqdm, on stderr) shows at least ``seconds`` simulated, and return its
    (exit code, stdout, stderr).  Fails the test if it ends before that."""
    import re
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=sigint_default)
    seen = b""
    try:
        while True:
            chunk = os.read(proc.stderr.fileno(), 4096)
            assert chunk, f"the run ended before {seconds:g} s were simulated: {seen[-500:]!r}"
            seen += chunk
            done = [int(x) for x in re.findall(rb"\| (\d+)/\d+ ", seen)]
            if done and max(done) >= seconds:
                break
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, stdout.decode("utf-8", "replace"), \
        (seen + stderr).decode("utf-8", "replace")


def fmu_script(module: str):
    """An FMU script (or the FMU base) of ``fmus/scripts/`` imported in this process,
    as the FMU's bridge imports it: with that folder on ``sys.path``, so that the
    modules beside it (``rendezvous_fmu_base``) are found."""
    import importlib

    from fmus.build import SCRIPTS

    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    return importlib.import_module(module)


class BuiltFmu:
    def __init__(self, path: Path, unzip_dir: str):
        self.path = path
        self.dir = unzip_dir
        self.md = read_model_description(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}



def make_callbacks(sink):
    from fmpy import calloc, free

    cb = fmi2CallbackFunctions()

    def logger(env, instance, status, category, message):
        sink.append((status, (category or b"").decode(), message.decode("utf-8", "replace")))

    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return cb


class Instance:
    """An fmpy FMU2Slave with a capturing logger and name-based access."""

    def __init__(self, fmu: BuiltFmu, name: str = "inst"):
        self.fmu = fmu
        self.messages = []
        self._callbacks = make_callbacks(self.messages)  # keep the ctypes callbacks alive
        self.slave = FMU2Slave(guid=fmu.md.guid, unzipDirectory=fmu.dir,
                               modelIdentifier=fmu.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.closed = False

    def initialize(self, params=None, inputs=None, start=0.0):
        self.slave.setupExperiment(startTime=start)
        self.slave.enterInitializationMode()
        self.set(**(params or {}))
        self.set(**(inputs or {}))
        self.slave.exitInitializationMode()

    def set(self, **values):
        reals = [(self.fmu.vr[k], float(v)) for k, v in values.items() if self.fmu.vars[k].type == "Real"]
        ints = [(self.fmu.vr[k], int(v)) for k, v in values.items() if self.fmu.vars[k].type == "Integer"]
        if reals:
            self.slave.setReal([r for r, _ in reals], [v for _, v in reals])
        if ints:
            self.slave.setInteger([r for r, _ in ints], [v for _, v in ints])

    def get(self, names):
        return list(self.slave.getReal([self.fmu.vr[n] for n in names]))

    def step(self, t, h):
        self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def errors(self):
        return [m for s, _, m in self.messages if s == FMI_ERROR]

    def close(self):
        if not self.closed:
            try:   # an instance that is not in step mode cannot terminate: free it anyway
                self.slave.terminate()
            except FMICallException:
                pass
            self.slave.freeInstance()
            self.closed = True


class PythonCalls:
    """The Python functions called inside the block (``with PythonCalls(...) as calls``:
    ``calls.names``, in call order) whose file name ends with one of ``files``, and, if
    ``names`` is given, whose name is one of those."""

    def __init__(self, files=("rendezvous_fmi_bridge.py", "rendezvous_fmu_base.py"),
                 names=None):
        self.files = tuple(files)
        self.only = None if names is None else frozenset(names)
        self.names = []

    def _hook(self, frame, event, arg):
        if event == "call" and frame.f_code.co_filename.endswith(self.files) \
                and (self.only is None or frame.f_code.co_name in self.only):
            self.names.append(frame.f_code.co_name)

    def __enter__(self):
        self._old = sys.getprofile()
        sys.setprofile(self._hook)
        return self

    def __exit__(self, *exc):
        sys.setprofile(self._old)


def assert_close(a, b, tol=1e-12, what=""):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert math.isfinite(x), what
        assert abs(x - y) <= tol, f"{what}: {x!r} != {y!r}"


# --------------------------------------------------------- FMI calls in a subprocess
#: The source of ``tools/fmpy_action_host.py``: a script that replays a list of FMI
#: calls in its own process (run it with :func:`run_actions`).
RUNNER = (Path(__file__).resolve().parents[1] / "tools" / "fmpy_action_host.py").read_text()


def run_actions(runner, actions, python=sys.executable, cwd=None, isolated=False):
    cmd = [python] + (["-I"] if isolated else []) + [str(runner)]
    proc = subprocess.run(cmd, input=json.dumps({"actions": actions}), capture_output=True,
                          text=True, timeout=120, cwd=cwd)
    assert proc.returncode == 0, f"host process died (exit {proc.returncode}):\n{proc.stderr[-3000:]}"
    lines = proc.stdout.strip().splitlines()
    assert lines[-1] == "SURVIVED", proc.stdout
    return json.loads(lines[-2])


def prebuilt_fmu_dir(fmus, dest: Path) -> Path:
    """A copy of the session's FMUs (name -> BuiltFmu) in ``dest`` with the source
    fingerprint, so that ``system.ensure_fmus`` (the export and run commands) uses
    them as they are instead of building every FMU."""
    import shutil

    from fmus.build import FINGERPRINT_FILE, source_fingerprint

    dest.mkdir(parents=True)
    for f in fmus.values():
        shutil.copy2(f.path, dest / f.path.name)
    (dest / FINGERPRINT_FILE).write_text(source_fingerprint() + "\n")
    return dest


# ------------------------------------------------------- environment without the project
def fmpy_env(python) -> Path:
    """The python of a virtual environment of the interpreter ``python`` (no system site
    packages) with only this session's fmpy version (and what it needs) installed.
    Made once per interpreter and fmpy version in the user's cache folder
    (``test-hosts/``), by one process at a time (a file lock: the test run's workers
    share it): installing fmpy takes 20-40 s per interpreter, checking the cached one
    0.1 s.  A cached environment whose check fails (an import error, a package of the
    project or jsbsim found) is made again."""
    import shutil

    import fmpy
    from filelock import FileLock

    from cosim.stepper_library import cache_dir

    version = subprocess.run([python, "-I", "-c", "import sys; print(sys.version.split()[0])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    folder = cache_dir() / "test-hosts" / f"python-{version}-fmpy-{fmpy.__version__}"
    probe = ("import importlib.util, fmpy; print(fmpy.__version__, [m for m in "
             "('jsbsim', 'plant_models', 'pythonfmu', 'cosim', 'guidance_fmu') "
             "if importlib.util.find_spec(m)])")

    def usable(env):
        if not (env / "bin" / "python").is_file():
            return False
        proc = subprocess.run([str(env / "bin" / "python"), "-I", "-c", probe],
                              capture_output=True, text=True, cwd=env)
        return proc.returncode == 0 and proc.stdout.split() == [fmpy.__version__, "[]"]

    folder.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(folder.parent / f".{folder.name}.lock")):
        if not usable(folder):
            work = folder.with_name(f".{folder.name}.{os.getpid()}")
            shutil.rmtree(work, ignore_errors=True)
            subprocess.run([python, "-m", "venv", "--without-pip", str(work)], check=True)
            subprocess.run([sys.executable, "-m", "pip", "--python",
                            str(work / "bin" / "python"), "install", "-q",
                            f"fmpy=={fmpy.__version__}"],
                           check=True, capture_output=True, timeout=900)
            assert usable(work)
            shutil.rmtree(folder, ignore_errors=True)
            os.replace(work, folder)
    return folder / "bin" / "python"


# ----------------------------------------------- batches of checks in a subprocess
#: stderr text that means the C heap or the interpreter was damaged, even when the
#: process still exited 0
HEAP_DAMAGE_MARKERS = ("corrupted", "double free", "free(): invalid", "malloc(): ",
                       "Segmentation fault", "Fatal Python error", "Aborted")


def run_check_batch(script, spec, checks, python=sys.executable, timeout=180):
    """Run the named checks of ``script`` (a file that, run as
    ``python script --child``, reads ``dict(spec, checks=[...])`` as JSON from stdin
    and prints ``@@start NAME``, ``@@call TEXT`` (before every FMI call),
    ``@@result JSON`` per check and ``@@survived`` at the end) in child processes.

    A crash (any exit other than a clean 0 after ``@@survived``) during a check is
    recorded as that check's result ``{"crashed": ...}`` with the exit code, the tail of
    stderr and the last FMI calls, and the checks after it run in a new process, so that
    every check is attributed.  Returns ``(results, processes)``: check name -> result
    dict, and one ``{"returncode", "stderr", "survived", "after"}`` per process (``after``:
    the last check started)."""
    results, processes = {}, []
    remaining = list(checks)
    while remaining:
        try:
            proc = subprocess.run([python, str(script), "--child"], capture_output=True,
                                  text=True, timeout=timeout,
                                  input=json.dumps(dict(spec, checks=remaining)))
            rc, out, err = proc.returncode, proc.stdout, proc.stderr
        except subprocess.TimeoutExpired as exc:
            rc = "timeout"
            out = exc.stdout.decode("utf-8", "replace") if isinstance(exc.stdout, bytes) else (exc.stdout or "")
            err = exc.stderr.decode("utf-8", "replace") if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        started, calls, survived = None, [], False
        for line in out.splitlines():
            if line.startswith("@@start "):
                started, calls = line[8:].strip(), []
            elif line.startswith("@@call "):
                calls.append(line[7:])
            elif line.startswith("@@result "):
                res = json.loads(line[9:])
                results[res["check"]] = res
                started = None
            elif line.strip() == "@@survived":
                survived = True
        processes.append({"returncode": rc, "stderr": err[-3000:], "survived": survived,
                          "after": started or (list(results)[-1] if results else None)})
        if started is not None:          # died inside a check
            results[started] = {"check": started, "crashed": True, "returncode": rc,
                                "stderr": err[-3000:], "calls": calls[-12:]}
            remaining = remaining[remaining.index(started) + 1:]
        else:
            remaining = [c for c in remaining if c not in results]
            if remaining and not survived:   # died between checks: attribute to the next
                results[remaining[0]] = {"check": remaining[0], "crashed": True,
                                         "returncode": rc, "stderr": err[-3000:], "calls": []}
                remaining = remaining[1:]
            elif remaining:
                raise RuntimeError(f"the child skipped checks {remaining}")
    return results, processes


def describe_crash(result) -> str:
    calls = "\n    ".join(result.get("calls") or ["(none)"])
    return (f"host process died during check {result['check']!r} (exit "
            f"{result['returncode']}); last FMI calls:\n    {calls}\nstderr tail:\n"
            f"{result['stderr'][-2000:]}")


#: The C test programs (hosts, test FMUs).
NATIVE_TESTS = Path(__file__).parent / "native"


def compile_host(name: str, out_dir: Path) -> Path:
    """``tests/native/<name>.c`` compiled into ``out_dir/<name>`` with the machine's C
    compiler: an FMI host with no Python in it (checked with ``ldd``)."""
    import shutil
    import subprocess

    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "a C compiler is needed to build FMUs; none found"
    exe = Path(out_dir) / name
    subprocess.run([cc, "-O1", "-o", str(exe), str(NATIVE_TESTS / f"{name}.c"), "-ldl"],
                   check=True)
    ldd = subprocess.run(["ldd", str(exe)], capture_output=True, text=True).stdout
    assert "python" not in ldd.lower(), ldd
    return exe
