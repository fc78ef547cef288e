"""Running an exported SSP in Ecos, an independent C++ co-simulation engine (PyPI ``ecospy``).

Ecos steps every instance from t to t + h with the inputs it had at t and then
transfers all connections: Jacobi coupling, like :class:`cosim.master.Master`'s
default.  It keeps time as a running sum (``t += h``), which drifts from ``k * h``
by about 1e-12 s per minute at 80 Hz; the FlightPlan FMU tolerates that (see
``plant_models.flight_plan.TIME_TOLERANCE``).

What this module takes care of, so that a test or a user can run Ecos on a fresh
machine with pip alone:

* **libtbb.so.12.** Ecos's library and its ``ecos`` executable need oneTBB's
  ``libtbb.so.12``.  The PyPI package ``tbb`` installs it into ``<prefix>/lib``,
  which is not on the loader's path: :func:`load_ecospy` loads it first (so that
  ``libecosc.so`` finds it already loaded) and :func:`host_environment` puts its
  folder on ``LD_LIBRARY_PATH`` for the executables.  Debian's ``libtbb12``
  package works as well.
* **Run bits.** The wheel installs the ``ecos`` and ``proxyfmu`` executables
  without their run bit; :func:`executables` copies them into a folder of ours with
  it.
* **Python in a non-Python host.** ``ecos`` and ``proxyfmu`` are C++ programs with
  no Python.  Nothing is needed for that: the FMUs' own binary (``fmus/native/``)
  loads the Python it was built with and starts it (no ``LD_PRELOAD``).
* **Threads and the GIL.** Ecos steps instances in parallel threads; the Python
  FMUs then fight over the GIL (about 20 times slower on 2 cores).
  :func:`simulate_ecos` runs Ecos in a worker process pinned to one core.
* **Litter.** Ecos writes ``logs/`` into the working directory and extracts the
  SSP and its FMUs into ``$TMPDIR/ecos_*``; every run here gets a temporary
  working and temporary folder, removed afterwards.
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib.util
import os
import pickle
import shutil
import site
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Sequence

from ..master import MasterResult, RunState, drive, interrupted_at, new_columns, step_count
from .ssp import PARAMETER_SET, connector_types

TBB_SONAME = "libtbb.so.12"
EXECUTABLES = ("ecos", "proxyfmu")


class EcosUnavailable(RuntimeError):
    """ecospy, its binaries or the libraries they need cannot be found."""


class EcosFailure(RuntimeError):
    """An Ecos run failed (the worker or the executable exited with an error)."""


# ----------------------------------------------------------------- installation
def package_dir() -> Path:
    """The installed ``ecospy`` package folder (found without importing it)."""
    spec = importlib.util.find_spec("ecospy")
    if spec is None or not spec.submodule_search_locations:
        raise EcosUnavailable("the Python package 'ecospy' is not installed: pip install ecospy tbb")
    return Path(list(spec.submodule_search_locations)[0])


def tbb_library() -> Path | None:
    """``libtbb.so.12`` installed by the PyPI package ``tbb`` (into ``<prefix>/lib``),
    or None when there is none (then the system's, e.g. Debian's ``libtbb12``, is
    used if present)."""
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix, site.getuserbase())):
        candidate = Path(prefix) / "lib" / TBB_SONAME
        if candidate.is_file():
            return candidate
    return None


def load_ecospy():
    """Import and return ``ecospy``, loading ``libtbb.so.12`` first."""
    if "ecospy" in sys.modules:
        return sys.modules["ecospy"]
    lib = tbb_library()
    try:
        ctypes.CDLL(str(lib) if lib is not None else TBB_SONAME, mode=ctypes.RTLD_GLOBAL)
    except OSError as exc:
        raise EcosUnavailable(f"Ecos needs {TBB_SONAME}: {exc}; install it with 'pip install tbb' "
                              f"(or Debian's libtbb12)") from None
    try:
        import ecospy
    except OSError as exc:
        raise EcosUnavailable(f"ecospy could not load its library: {exc}") from None
    return ecospy


def executables(dest: Path) -> dict[str, Path]:
    """Copy ``ecos`` and ``proxyfmu`` from the ecospy wheel into ``dest`` with their
    run bit; returns name -> path."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    suffix = ".exe" if os.name == "nt" else ""
    out = {}
    for name in EXECUTABLES:
        src = package_dir() / "binaries" / (name + suffix)
        if not src.is_file():
            raise EcosUnavailable(f"ecospy has no {src.name} in {src.parent}")
        target = dest / src.name
        shutil.copy2(src, target)
        target.chmod(target.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        out[name] = target
    return out


def host_environment(tmp: Path, bin_dir: Path | None = None) -> dict:
    """Environment for a non-Python Ecos process: ``TMPDIR`` in ``tmp``, the tbb
    folder on ``LD_LIBRARY_PATH`` and ``bin_dir`` first on ``PATH`` (where Ecos looks
    for ``proxyfmu``).  No libpython preload: the FMUs load their Python."""
    env = dict(os.environ)
    env["TMPDIR"] = str(tmp)
    lib = tbb_library()
    if lib is not None:
        env["LD_LIBRARY_PATH"] = os.pathsep.join(
            p for p in (str(lib.parent), env.get("LD_LIBRARY_PATH")) if p)
    env.pop("LD_PRELOAD", None)
    if bin_dir is not None:
        env["PATH"] = os.pathsep.join((str(bin_dir), env.get("PATH", "")))
    return env


# ------------------------------------------------------------- in-process runs
class EcosMaster(contextlib.AbstractContextManager):
    """An SSP in Ecos behind the run interface of :class:`cosim.master.Master`, so
    that :func:`cosim.system.run` drives it with the same rendezvous monitor.

    Variables are named ``instance.variable`` as in the master (Ecos's own form is
    ``instance::variable``).  Time is reported as ``k * h``; Ecos's running sum is
    within 1e-11 s of it."""

    def __init__(self, ssp_path: str | Path, step: float, parameter_set: str | None = PARAMETER_SET):
        self.ssp_path = Path(ssp_path)
        self.step = step
        self.parameter_set = parameter_set
        self.types = connector_types(self.ssp_path)
        self._sim = None

    def _getter(self, ref: str) -> Callable[[], float]:
        if ref not in self.types:
            raise KeyError(f"{self.ssp_path.name} has no connector {ref!r}")
        name = ref.replace(".", "::", 1)
        kind = self.types[ref]
        sim = self._sim
        if kind == "Real":
            return lambda: sim.get_real(name)
        if kind == "Integer":
            return lambda: float(sim.get_integer(name))
        if kind == "Boolean":
            return lambda: float(sim.get_bool(name))
        raise KeyError(f"{ref}: {kind} variables cannot be recorded")

    def start(self) -> None:
        if self._sim is None:
            ecospy = load_ecospy()
            self._sim = ecospy.EcosSimulation(step_size=self.step, ssp_path=str(self.ssp_path))
            if not self._sim.init(parameter_set=self.parameter_set):
                raise EcosFailure(f"Ecos could not initialise {self.ssp_path}: "
                                  f"{ecospy.EcosLib.get_last_error()}")

    def close(self) -> None:
        if self._sim is not None:
            try:
                self._sim.terminate()
            finally:
                self._sim.free()
                self._sim = None

    def __exit__(self, *exc) -> None:
        self.close()

    def run(self, stop_time: float, record: Sequence[str] = (), record_every: int = 1,
            stop_condition=None, watch: Sequence[str] = (), progress=None) -> MasterResult:
        self.start()
        rec = [(ref, self._getter(ref)) for ref in record]
        wat = [(ref, self._getter(ref)) for ref in watch]
        columns = new_columns(record)

        def snapshot(t):
            columns["time"].append(t)
            for ref, get in rec:
                columns[ref].append(get())

        step = self._sim.step
        h = self.step
        state, error = RunState(), None
        wall0 = time.perf_counter()
        try:
            snapshot(0.0)
            drive(state, h, step_count(stop_time, h), lambda t, h: step(),
                  lambda: {ref: get() for ref, get in wat}, snapshot, record_every,
                  stop_condition, progress)
        except KeyboardInterrupt:
            error = interrupted_at(state, h)
        except Exception as exc:    # Ecos reports failures as plain exceptions
            error = f"Ecos failed at t = {state.n * h:.4f} s: {exc}"
        return MasterResult(columns, state.n, state.n * h, time.perf_counter() - wall0,
                            state.stopped, error)


def _worker(job_path: str) -> int:
    """Body of the worker process: pin to one core, run the job, write the result."""
    job = pickle.loads(Path(job_path).read_bytes())
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[0]})    # before Ecos creates its thread pool
    if job.get("bin_dir"):
        os.environ["PATH"] = os.pathsep.join((job["bin_dir"], os.environ.get("PATH", "")))
    from .. import system

    case = job["case"]
    with EcosMaster(job["ssp"], case.step) as master:
        if job["mode"] == "rendezvous":
            result = system.run(case, master, record_every=job["record_every"],
                                extra_record=job["extra_record"])
        else:
            result = master.run(case.stop_time, record=job["record"],
                                record_every=job["record_every"])
    Path(job["out"]).write_bytes(pickle.dumps(result))
    return 0


def run_worker(job: dict, keep: Path | None = None, timeout: float = 900.0):
    """Run ``job`` (see :func:`_worker`) in a fresh worker process; returns its result
    and output.  ``keep``: copy Ecos's ``logs/`` folder there."""
    tmp = Path(tempfile.mkdtemp(prefix="rendezvous-ecos-"))
    try:
        job = dict(job, out=str(tmp / "result.pickle"))
        if job.get("proxy"):
            job["bin_dir"] = str(executables(tmp / "bin")["ecos"].parent)
        (tmp / "job.pickle").write_bytes(pickle.dumps(job))
        env = dict(os.environ, TMPDIR=str(tmp))
        env.pop("LD_PRELOAD", None)
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        proc = subprocess.run([sys.executable, "-m", "cosim.interop.ecos", "--worker",
                               str(tmp / "job.pickle")], cwd=tmp, env=env,
                              capture_output=True, text=True, timeout=timeout)
        if keep is not None and (tmp / "logs").is_dir():
            shutil.copytree(tmp / "logs", keep, dirs_exist_ok=True)
        if proc.returncode != 0 or not (tmp / "result.pickle").is_file():
            raise EcosFailure(f"the Ecos worker exited with status {proc.returncode}:\n"
                              f"{(proc.stdout + proc.stderr)[-4000:]}")
        return pickle.loads((tmp / "result.pickle").read_bytes()), proc.stdout + proc.stderr
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def simulate_ecos(case, ssp_path: str | Path, record_every: int = 1, extra_record=(),
             proxy: bool = False, logs: Path | None = None):
    """Run ``case``'s exported SSP in Ecos to rendezvous (or the stop time), in a
    worker process pinned to one core; returns a :class:`cosim.case.Result`
    like :func:`cosim.system.simulate_fmus`.

    ``proxy``: the SSP names ``proxyfmu://`` sources (``proxyfmu`` is put on the
    worker's ``PATH``).  ``logs``: copy Ecos's ``logs/`` folder there."""
    result, _ = run_worker({"mode": "rendezvous", "case": case, "ssp": str(Path(ssp_path).resolve()),
                             "record_every": record_every, "extra_record": list(extra_record),
                             "proxy": proxy}, keep=logs)
    return result


# ------------------------------------------------------------ the ecos program
def shell_environment(bin_dir: Path) -> str:
    """Shell lines that make the ``ecos`` and ``proxyfmu`` programs usable from a
    shell: copies them (with run bit) into ``bin_dir`` and exports ``PATH`` and
    ``LD_LIBRARY_PATH`` (libtbb.so.12)."""
    import shlex

    exe = executables(Path(bin_dir).resolve())["ecos"]
    lines = [f"export PATH={shlex.quote(str(exe.parent))}:\"$PATH\""]
    lib = tbb_library()
    if lib is not None:
        lines.append(f"export LD_LIBRARY_PATH={shlex.quote(str(lib.parent))}"
                     f"${{LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}}")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """The worker process's entry point (``python -m cosim.interop.ecos --worker JOB``);
    not a user command: ``rendezvous ecos-env DIR`` prints the shell exports."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) == 2 and argv[0] == "--worker":
        return _worker(argv[1])
    print("usage: python -m cosim.interop.ecos --worker JOB  (internal; see rendezvous "
          "ecos-env --help)", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
