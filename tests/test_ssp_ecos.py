"""SSP export, and the exported system in Ecos: an independent C++ co-simulation engine
(PyPI ``ecospy``), in-process, with the guidance in a separate non-Python process
(Ecos's ``proxyfmu``), and under the ``ecos`` command-line program.

Ecos couples like the fmpy master's Jacobi mode: every instance steps with the
inputs of the communication point, then all connections are transferred.  The
60 s segments below are compared with the master in that mode.
"""

from __future__ import annotations

import dataclasses
import math
import zipfile
from pathlib import Path

import pytest
from click.testing import CliRunner

import doc_blocks
import ecos_support
from fmu_support import prebuilt_fmu_dir

from cosim import scenario, system
from cosim.interop import ecos, ssp
from cosim.cli import main as cli_main
from plant_models import FlightPlan, Segment

STEP = 0.0125
SEGMENT_S = 60.0
#: The note's published end state (Table 2): distance, heading and airspeed errors.
NOTE_DISTANCE_FT, NOTE_HEADING_DEG, NOTE_AIRSPEED_FPS = 19.0, 0.01, 0.7


@pytest.fixture(scope="module")
def fmu_dir(fmus) -> Path:
    dirs = {f.path.parent for f in fmus.values()}
    assert len(dirs) == 1
    return dirs.pop()


@pytest.fixture(scope="module")
def case():
    return scenario.load("fig2").case


@pytest.fixture(scope="module")
def segment(case):
    return dataclasses.replace(case, stop_time=SEGMENT_S)


@pytest.fixture(scope="module")
def ssp_file(tmp_path_factory, case, fmu_dir) -> Path:
    return ssp.export_ssp(case, fmu_dir, tmp_path_factory.mktemp("ssp") / "fig2.ssp")


@pytest.fixture(scope="module")
def master_segment(segment, fmu_dir):
    """The fmpy master's 60 s trajectory, Jacobi coupling (the default)."""
    with system.build_master(segment, fmu_dir) as m:
        assert m.order is None
        res = m.run(segment.stop_time, record=system.RECORDED)
    assert res.error is None and res.steps == round(SEGMENT_S / STEP)
    return res.columns


def _max_relative_error(got: dict, want: dict, names) -> tuple[float, str]:
    worst, where = 0.0, ""
    for name in names:
        assert len(got[name]) == len(want[name]), name
        for k, (a, b) in enumerate(zip(got[name], want[name])):
            assert math.isfinite(a), (name, k)
            err = abs(a - b) / max(abs(b), 1e-9)
            if err > worst:
                worst, where = err, f"{name}[{k}]: {a!r} vs {b!r}"
    return worst, where


# ------------------------------------------------------------------ the SSP itself
def test_exported_ssp_passes_fmpy_schema_validation_and_carries_the_system(ssp_file, case,
                                                                           fmu_dir):
    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(ssp_file), validate=True)      # raises on any schema violation
    assert ssd.version == "1.0"
    comps = system.components(case, fmu_dir)
    elements = {e.name: e for e in ssd.system.elements}
    assert list(elements) == [c.name for c in comps]
    got = [(c.startElement, c.startConnector, c.endElement, c.endConnector)
           for c in ssd.system.connections]
    want = [tuple(con.source.split(".", 1) + con.target.split(".", 1))
            for con in system.connections()]
    assert got == want

    with zipfile.ZipFile(ssp_file) as zf:
        names = set(zf.namelist())
        for c in comps:
            # each FMU is in the archive once, byte for byte the built one
            assert zf.read(f"resources/{Path(c.fmu).name}") == Path(c.fmu).read_bytes()
    assert {n for n in names if n.endswith(".fmu")} == {
        f"resources/{Path(c.fmu).name}" for c in comps}

    for c in comps:
        element = elements[c.name]
        assert element.source == f"resources/{Path(c.fmu).name}"
        md = {v.name: v for v in read_model_description(str(c.fmu)).modelVariables}
        # every input and output is a connector, and so is every parameter set
        kinds = {con.name: con.kind for con in element.connectors}
        for v in md.values():
            if v.causality in ("input", "output"):
                assert kinds[v.name] == v.causality, (c.name, v.name)
        for p in c.parameters:
            assert kinds[p] == "parameter"
        # the scenario's values, exactly, with the FMU's units
        (binding,) = element.parameterBindings
        assert binding.source == f"resources/{c.name}.ssv"
        (pset,) = binding.parameterValues
        assert pset.name == ssp.PARAMETER_SET
        values = {p.name: p for p in pset.parameters}
        assert list(values) == list(c.parameters)
        for name, value in c.parameters.items():
            p = values[name]
            assert p.type == md[name].type
            if p.type == "Real":
                assert float(p.value) == float(value), (c.name, name)
                assert p.unit == md[name].unit
            else:
                assert int(p.value) == int(value)

    # connector types and units come from the model descriptions
    types = ssp.connector_types(ssp_file)
    assert types["guidance.mode"] == "Integer" and types["receiver.north"] == "Real"
    with zipfile.ZipFile(ssp_file) as zf:
        ssd_text = zf.read("SystemStructure.ssd").decode()
    assert '<ssd:Connector name="heading_rate_cmd" kind="output">' in ssd_text
    assert '<ssc:Real unit="rad/s" />' in ssd_text
    units = {u.name for u in ssd.units}
    assert {"m", "m/s", "m/s2", "rad", "rad/s", "s", "1"} <= units


def test_export_ssp_command_writes_a_valid_archive(fmus, tmp_path):
    from fmpy.ssp.ssd import read_ssd

    out = tmp_path / "out" / "table2_square.ssp"
    fmu_dir = prebuilt_fmu_dir(fmus, tmp_path / "fmus")
    result = CliRunner().invoke(cli_main, ["export-ssp", "table2_square", "--out", str(out),
                                           "--fmus", str(fmu_dir)])
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.output
    ssd = read_ssd(str(out), validate=True)
    receiver = next(e for e in ssd.system.elements if e.name == "receiver")
    params = {p.name: float(p.value) for p in receiver.parameterBindings[0]
              .parameterValues[0].parameters}
    sc = scenario.load("table2_square").case
    assert params["initial_east"] == sc.receiver["east"]
    assert not list(out.parent.glob(".*partial"))
    bad = CliRunner().invoke(cli_main, ["export-ssp", "no_such_scenario", "--out",
                                        str(tmp_path / "x.ssp")])
    assert bad.exit_code == 2 and not (tmp_path / "x.ssp").exists()


def test_flight_plan_switches_on_the_same_step_with_accumulated_time():
    """Ecos (and fmpy's container) keep time as t += h; after 2400 steps of 1/80 s
    that is 29.99999999999883 s, not 30 s.  The plan treats it as 30 s."""
    plan = FlightPlan([Segment(30.0, 90.0, 0.01, 0.0)])
    t = 0.0
    for _ in range(2400):
        t += STEP
    assert t < 30.0
    assert plan.commands(t) == (0.01, 0.0) == plan.commands(30.0)
    assert plan.commands(30.0 - STEP) == (0.0, 0.0)
    t = 0.0
    for _ in range(9600):
        t += STEP
    assert t > 120.0 and plan.commands(t) == (0.0, 0.0) == plan.commands(120.0)
    assert plan.commands(120.0 - STEP) == (0.01, 0.0)


# ------------------------------------------------------------------- Ecos in-process
def test_ecos_runs_the_ssp_like_the_master_with_jacobi_coupling(ssp_file, segment, fmu_dir,
                                                                 master_segment):
    res = ecos_support.trajectory(segment, ssp_file, system.RECORDED)
    assert res.error is None and res.steps == round(SEGMENT_S / STEP)
    assert res.columns["time"] == master_segment["time"]
    worst, where = _max_relative_error(res.columns, master_segment, system.RECORDED)
    print(f"\nEcos vs master (Jacobi), 60 s: max relative error {worst:.3g} {where}; "
          f"Ecos {res.steps} steps in {res.wall_time:.2f} s")
    assert worst <= 1e-6, where
    # the tanker turned and the guidance went through PN during the segment
    assert max(res.columns["tanker.heading"]) > 0.5
    assert {1.0} <= set(res.columns["guidance.mode"])

    # the coupling matters: Gauss-Seidel is a different trajectory, so the match above
    # identifies Ecos's coupling as Jacobi
    with system.build_master(segment, fmu_dir, order=system.GAUSS_SEIDEL_ORDER) as m:
        gs = m.run(segment.stop_time, record=system.RECORDED).columns
    gs_err, _ = _max_relative_error(gs, master_segment, ["receiver.north", "receiver.east"])
    assert gs_err > 1e-6


def test_ecos_flies_the_full_scenario_to_rendezvous(ssp_file, case, fmu_dir):
    res = ecos.simulate_ecos(case, ssp_file, record_every=80)
    assert res.error is None
    assert res.rendezvous, res.final
    ref = system.simulate_fmus(case, fmu_dir, record_every=80)
    print(f"\nEcos: rendezvous at {res.time} s ({res.steps} steps, {res.wall_time:.2f} s "
          f"wall); master: {ref.time} s ({ref.wall_time:.2f} s wall)")
    assert res.time == ref.time and res.steps == ref.steps
    ft, deg, fps = 0.3048, math.pi / 180.0, 0.3048
    assert res.final["distance"] < NOTE_DISTANCE_FT * ft
    assert res.final["heading_error"] < NOTE_HEADING_DEG * deg
    assert res.final["airspeed_error"] < NOTE_AIRSPEED_FPS * fps
    for key, value in ref.final.items():
        assert res.final[key] == pytest.approx(value, rel=1e-6, abs=1e-9), key


def test_ecos_worker_leaves_no_temporary_folders(ssp_file, segment, tmp_path, monkeypatch):
    """Ecos writes logs/ into its working directory and ecos_* folders into TMPDIR;
    both are the worker's own temporary folder, removed afterwards."""
    import tempfile

    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)     # re-read TMPDIR
    try:
        short = dataclasses.replace(segment, stop_time=1.0)
        res = ecos_support.trajectory(short, ssp_file, ["receiver.north"])
        assert res.steps == 80
    finally:
        monkeypatch.setattr(tempfile, "tempdir", None)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------- non-Python hosts
def test_guidance_fmu_runs_in_ecos_proxy_process_without_preload(
        case, segment, fmu_dir, master_segment, tmp_path):
    """The guidance instance runs out of process, in Ecos's proxyfmu: a C++ program,
    not Python, with no libpython preloaded (the FMU's binary loads its Python); the
    results are the master's."""
    proxy_ssp = ssp.export_ssp(case, fmu_dir, tmp_path / "fig2_proxy.ssp", sources={
        "guidance": "proxyfmu://localhost?file=resources/RendezvousGuidance.fmu"})
    logs = tmp_path / "logs"
    res = ecos_support.trajectory(segment, proxy_ssp, system.RECORDED, proxy=True, logs=logs)
    assert res.error is None
    worst, where = _max_relative_error(res.columns, master_segment, system.RECORDED)
    assert worst <= 1e-6, where
    log = (logs / "guidance.txt").read_text()
    assert "[proxyfmu]" in log and "--instanceName 'guidance'" in log
    assert "RendezvousGuidance.fmu" in log and "Client handler exit" in log
    exe = ecos.package_dir() / "binaries" / "proxyfmu"
    assert exe.read_bytes()[:4] == b"\x7fELF"          # a native program


def test_ecos_program_runs_the_ssp_without_preload(ssp_file, segment, master_segment):
    """``ecos simulate`` (a C++ executable) runs the whole SSP: every FMU in a process
    that is not Python, with no libpython preloaded and LD_PRELOAD removed from its
    environment.  Its CSV has 6 decimals, so the match is to 1e-6 absolute."""
    names = ["receiver.north", "receiver.east", "tanker.north", "tanker.east",
             "guidance.range", "guidance.t_hat", "receiver.heading", "tanker.heading"]
    proc, cols = ecos_support.run_program(ssp_file, segment.step, segment.stop_time, names)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert cols is not None
    assert cols["iterations"] == [float(k) for k in range(len(master_segment["time"]))]
    for name in names:
        assert len(cols[name]) == len(master_segment[name])
        err = max(abs(a - b) for a, b in zip(cols[name], master_segment[name]))
        assert err <= 1e-6, (name, err)
    assert "LD_PRELOAD" not in ecos.host_environment(Path("/tmp"))


def test_documented_ecos_commands_run_the_ssp_with_pip_installed_libraries(ssp_file, tmp_path):
    """docs/interop.md's shell steps: ``eval "$(rendezvous ecos-env DIR)"`` then
    ``ecos simulate ...``.  libtbb.so.12 comes from the PyPI package tbb, installed
    by pip with the project; nothing from the system's package manager."""
    import shlex
    import subprocess
    import sys

    lib = ecos.tbb_library()
    import site

    assert lib is not None and lib.name == "libtbb.so.12"     # <prefix>/lib, from pip
    assert lib.parent.parent in {Path(sys.prefix), Path(sys.base_prefix),
                                 Path(site.getuserbase())}
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    script = (f'eval "$({shlex.quote(sys.executable)} -m cosim.cli ecos-env {tmp_path / "bin"})"\n'
              f'cd {shlex.quote(str(run_dir))}\n'
              f'ecos simulate --path {shlex.quote(str(ssp_file))} --stepSize 0.0125 '
              f'--stopTime 1 --parameterSet scenario --noParallel\n')
    env = dict(__import__("os").environ, TMPDIR=str(run_dir))
    proc = subprocess.run(["bash", "-c", script], capture_output=True, text=True, env=env,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    rows = (run_dir / "fig2.csv").read_text().splitlines()
    assert rows[0].startswith("iterations, time, ") and len(rows) == 1 + 81   # t = 0 .. 1 s
    assert "guidance::range[REAL]" in rows[0]


def test_the_documented_python_example_runs(ssp_file, tmp_path, monkeypatch, capsys):
    """docs/interop.md's Python block, as written, next to an exported fig2.ssp."""
    block = doc_blocks.blocks("docs/interop.md", "python")[0]
    (tmp_path / "fig2.ssp").write_bytes(ssp_file.read_bytes())
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "docs/interop.md (python)", "exec"), {})
    assert capsys.readouterr().out.split() == ["True", "229.1125"]
