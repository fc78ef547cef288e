"""Session fixtures of the FMU tests: every FMU built once, the subprocess
runner, and a clean virtual environment (see ``fmu_support``).

Under pytest-xdist (the README's test command runs two workers) the expensive ones
are made once per test run, not once per worker: :func:`once_per_run` makes them in
a folder the workers share, behind a file lock."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import textwrap
import time
from pathlib import Path

import pytest


def once_per_run(tmp_path_factory, name: str, make) -> Path:
    """The folder ``name`` of this test run, made by ``make(folder)`` by the first
    process that asks for it; the others wait for it on a file lock and use it as it is.
    Without xdist it is a folder of the session's own; under xdist it lies in the run's
    temporary root, which holds every worker's own folder."""
    from filelock import FileLock

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent
    folder, done = root / name, root / f"{name}.done"
    with FileLock(str(root / f"{name}.lock")):
        if not done.exists():
            shutil.rmtree(folder, ignore_errors=True)     # a make that failed half-way
            folder.mkdir()
            make(folder)
            done.touch()
    return folder


def _build_fmus(out: Path) -> None:
    from fmpy import extract

    from fmus.build import build_fmus, write_fingerprint
    from fmu_support import ALL_FMU_NAMES

    t0 = time.perf_counter()
    paths = build_fmus(out, ALL_FMU_NAMES)
    print(f"\nbuilt {len(paths)} FMUs in {time.perf_counter() - t0:.2f} s")
    assert sorted(p.name for p in paths) == sorted(f"{n}.fmu" for n in ALL_FMU_NAMES)
    # built from these sources: a command handed this folder uses the FMUs as they are
    write_fingerprint(out)
    for p in paths:
        extract(str(p), unzipdir=str(out / (p.stem + "_unzipped")))


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """All project FMUs, built once per test run: name -> BuiltFmu.  Shared by every
    test (and both xdist workers): read them, copy them to change them."""
    from fmu_support import ALL_FMU_NAMES, BuiltFmu

    out = once_per_run(tmp_path_factory, "fmus", _build_fmus)
    return {n: BuiltFmu(out / f"{n}.fmu", str(out / f"{n}_unzipped")) for n in ALL_FMU_NAMES}


@pytest.fixture(scope="session")
def sc_fmus(fmus, tmp_path_factory):
    """The session's FMI 2.0 FMUs and the FMI 3.0 guidance FMU made self-contained
    (written under umask 022), once per test run, with their win64 part where this
    machine can make and run it (``wine_support.missing``): name -> BuiltFmu, and
    ``FMI3_NAME + ":ordinary"`` for the FMI 3.0 guidance as built.
    tests/test_self_contained.py runs their Linux side, tests/test_win64.py their
    Windows side."""
    from fmpy import extract

    import wine_support
    from fmu_support import FMU_NAMES, BuiltFmu
    from fmus import runtime_bundle

    names = FMU_NAMES + (wine_support.FMI3_NAME,)

    def make(out: Path) -> None:
        pairs = [(fmus[n].path, out / f"{n}.fmu") for n in names]
        platforms = ("linux64",) if wine_support.missing() else ("linux64", "win64")
        old = os.umask(0o022)
        try:
            made = runtime_bundle.make_self_contained_all(pairs, platforms)
        finally:
            os.umask(old)
        for p in made:
            extract(str(p), unzipdir=str(out / f"{p.stem}_unzipped"))

    out = once_per_run(tmp_path_factory, "self_contained", make)
    built = {n: BuiltFmu(out / f"{n}.fmu", str(out / f"{n}_unzipped")) for n in names}
    built[wine_support.FMI3_NAME + ":ordinary"] = fmus[wine_support.FMI3_NAME]
    return built


@pytest.fixture(scope="session")
def host(tmp_path_factory):
    """The FMI 2.0 C host (tests/native/fmi2_host.c), no Python in it."""
    from fmu_support import compile_host

    return compile_host("fmi2_host", tmp_path_factory.mktemp("fmi2_host"))


@pytest.fixture(scope="session")
def host3(tmp_path_factory):
    """The FMI 3.0 C host (tests/native/fmi3_host.c), no Python in it."""
    from fmu_support import compile_host

    return compile_host("fmi3_host", tmp_path_factory.mktemp("fmi3_host"))


@pytest.fixture
def open_instances():
    """Factory of fmu_support.Instance objects, all terminated and freed at the end."""
    from fmu_support import Instance

    made = []

    def factory(fmu, name="inst"):
        inst = Instance(fmu, name)
        made.append(inst)
        return inst

    yield factory
    for inst in made:
        inst.close()


@pytest.fixture(scope="session")
def runner(tmp_path_factory):
    from fmu_support import RUNNER

    path = tmp_path_factory.mktemp("runner") / "fmu_runner.py"
    path.write_text(RUNNER)
    return path


@pytest.fixture(scope="session")
def clean_python(tmp_path_factory):
    """(python, root) of a virtual environment of this interpreter with fmpy only, kept
    in the user's cache folder as those of the other interpreters are
    (:func:`fmu_support.fmpy_env`)."""
    import sys

    from fmu_support import fmpy_env

    py = fmpy_env(sys.executable)
    root = py.parents[1]
    probe = subprocess.run([str(py), "-I", "-c", textwrap.dedent("""
        import importlib.util
        print([m for m in ("fmpy", "plant_models", "cosim", "guidance_fmu", "pythonfmu")
               if importlib.util.find_spec(m) is not None])
        """)], capture_output=True, text=True, cwd=root, check=True)
    assert probe.stdout.strip() == "['fmpy']", probe.stdout + probe.stderr
    return py, root


@pytest.fixture(scope="session")
def fig2_cli_run(fmus, tmp_path_factory):
    """``rendezvous run fig2 --quiet`` on the session's FMUs, run once per test run for
    the modules that compare another path (the Python API, an exported SSP) with the
    command line: (exit code, output, outputs folder).  The folder is shared: read it,
    do not write into it."""
    from click.testing import CliRunner

    from cosim import cli
    from fmu_support import prebuilt_fmu_dir

    def run(root: Path) -> None:
        fmu_dir = prebuilt_fmu_dir(fmus, root / "fmus")
        res = CliRunner().invoke(cli.main, ["run", "fig2", "--out", str(root / "run"), "--fmus",
                                            str(fmu_dir), "--quiet"], catch_exceptions=False)
        (root / "invocation.json").write_text(json.dumps([res.exit_code, res.output]))

    root = once_per_run(tmp_path_factory, "fig2_cli_run", run)
    exit_code, output = json.loads((root / "invocation.json").read_text())
    return exit_code, output, root / "run"


@pytest.fixture(scope="session")
def fig2_api_run(fmus, tmp_path_factory):
    """``cosim.run("fig2")`` through the session's FMUs, run once for the modules that
    check the Python API's run (test_api) or compare an own FMU with the shipped plant
    (test_byo_aircraft).  Shared: read it, do not change it."""
    import cosim
    from fmu_support import prebuilt_fmu_dir

    fmu_dir = prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("fig2_api_run") / "fmus")
    return cosim.run("fig2", fmu_dir=fmu_dir)
