"""Session fixtures of the FMU tests: every FMU built once, the subprocess
runner, and a clean virtual environment (see ``fmu_support``)."""

from __future__ import annotations

import subprocess
import textwrap
import time

import pytest


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """All project FMUs in both FMI versions, built once per session: name (the FMI 3.0
    build's: ``fmus.build.versioned_name(name, 3)``) -> BuiltFmu."""
    from fmpy import extract

    from fmus.build import build_fmus
    from fmu_support import ALL_FMU_NAMES, BuiltFmu

    out = tmp_path_factory.mktemp("fmus")
    t0 = time.perf_counter()
    paths = build_fmus(out, ALL_FMU_NAMES)
    elapsed = time.perf_counter() - t0
    print(f"\nbuilt {len(paths)} FMUs in {elapsed:.2f} s")
    assert sorted(p.name for p in paths) == sorted(f"{n}.fmu" for n in ALL_FMU_NAMES)
    built = {}
    for p in paths:
        d = str(extract(str(p), unzipdir=str(out / (p.stem + "_unzipped"))))
        built[p.stem] = BuiltFmu(p, d)
    return built


@pytest.fixture(scope="session")
def sc_fmus(fmus, tmp_path_factory):
    """The session's FMUs and the FMI 3.0 guidance FMU made self-contained (written
    under umask 022), with their win64 part where this machine can make and run it
    (``wine_support.missing``): name -> BuiltFmu.  tests/test_self_contained.py runs
    their Linux side, tests/test_win64.py their Windows side."""
    import os

    from fmpy import extract

    import wine_support
    from fmu_support import FMU_NAMES, BuiltFmu
    from fmus import runtime_bundle
    from fmus.build import build_fmus

    out = tmp_path_factory.mktemp("self_contained")
    (fmi3,) = build_fmus(out / "ordinary", [wine_support.FMI3_NAME])
    pairs = [(fmus[n].path, out / f"{n}.fmu") for n in FMU_NAMES] + [(fmi3, out / fmi3.name)]
    platforms = ("linux64",) if wine_support.missing() else ("linux64", "win64")
    old = os.umask(0o022)
    try:
        made = runtime_bundle.make_self_contained_all(pairs, platforms)
    finally:
        os.umask(old)
    built = {p.stem: BuiltFmu(p, str(extract(str(p), unzipdir=str(out / f"{p.stem}_unzipped"))))
             for p in made}
    built[wine_support.FMI3_NAME + ":ordinary"] = BuiltFmu(
        fmi3, str(extract(str(fmi3), unzipdir=str(out / "ordinary_unzipped"))))
    return built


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
    """(python, root) of a virtual environment with fmpy only, created once per session."""
    from fmu_support import fmpy_only_env

    root = tmp_path_factory.mktemp("clean_env")
    py, how = fmpy_only_env(root)
    print(f"\nclean environment: {how}")
    probe = subprocess.run([str(py), "-I", "-c", textwrap.dedent("""
        import importlib.util
        print([m for m in ("fmpy", "plant_models", "cosim", "guidance_fmu", "pythonfmu")
               if importlib.util.find_spec(m) is not None])
        """)], capture_output=True, text=True, cwd=root, check=True)
    assert probe.stdout.strip() == "['fmpy']", probe.stdout + probe.stderr
    return py, root


@pytest.fixture(scope="session")
def fig2_cli_run(fmus, tmp_path_factory):
    """``rendezvous run fig2 --quiet`` on the session's FMUs, run once for the modules
    that compare another path (the Python API, an exported SSP) with the command line:
    (exit code, output, outputs folder).  The folder is shared: read it, do not write
    into it."""
    from click.testing import CliRunner

    from cosim import cli
    from fmu_support import prebuilt_fmu_dir

    root = tmp_path_factory.mktemp("fig2_cli_run")
    fmu_dir = prebuilt_fmu_dir(fmus, root / "fmus")
    res = CliRunner().invoke(cli.main, ["run", "fig2", "--out", str(root / "run"), "--fmus",
                                        str(fmu_dir), "--quiet"], catch_exceptions=False)
    return res.exit_code, res.output, root / "run"


@pytest.fixture(scope="session")
def fig2_api_run(fmus, tmp_path_factory):
    """``cosim.run("fig2")`` through the session's FMUs, run once for the modules that
    check the Python API's run (test_api) or compare an own FMU with the shipped plant
    (test_byo_aircraft).  Shared: read it, do not change it."""
    import cosim
    from fmu_support import prebuilt_fmu_dir

    fmu_dir = prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("fig2_api_run") / "fmus")
    return cosim.run("fig2", fmu_dir=fmu_dir)
