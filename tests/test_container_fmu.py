"""The whole rendezvous system as one FMU (fmpy's Container FMU), run with the
``fmpy simulate`` command line."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import zipfile

from click.testing import CliRunner

from cosim import scenario, system
from cosim.interop import container
from cosim.cli import main as cli_main

FT = 0.3048


def test_container_fmu_of_the_system_reaches_rendezvous_under_fmpy_simulate(fmus, tmp_path,
                                                                           fig2_api_run):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    from fmu_support import prebuilt_fmu_dir

    case = scenario.load("fig2").case
    fmu_dir = prebuilt_fmu_dir(fmus, tmp_path / "fmus")
    out = tmp_path / "fig2_system.fmu"
    result = CliRunner().invoke(cli_main, ["export-fmu", "fig2", "--out", str(out),
                                           "--fmus", str(fmu_dir)])
    assert result.exit_code == 0, result.output
    assert validate_fmu(str(out)) == []

    # one FMU: the six instances, their connections, the scenario as parameters
    with zipfile.ZipFile(out) as zf:
        config = json.loads(zf.read("resources/container.json"))
        names = set(zf.namelist())
    comps = system.components(case, fmu_dir)
    assert [c["name"] for c in config["components"]] == [c.name for c in comps]
    assert len(config["connections"]) == len(system.connections())
    for c in ("RendezvousGuidance", "PointMassAircraft", "WindField", "FlightPlan"):
        assert f"resources/{c}/binaries/linux64/{c}.so" in names
    md = {v.name: v for v in read_model_description(str(out)).modelVariables}
    assert float(md["receiver.initial_east"].start) == case.receiver["east"]
    assert md["guidance.range"].causality == "output" and md["guidance.range"].unit == "m"

    csv_path = tmp_path / "fig2_system.csv"
    proc = subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(out), "--stop-time",
                           "300", "--output-interval", repr(case.step), "--output-file",
                           str(csv_path)], capture_output=True, text=True, timeout=600,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    with open(csv_path, newline="") as f:
        rows = list(csv.reader(f))
    cols = {name: [float(r[i]) for r in rows[1:]] for i, name in enumerate(rows[0])}
    assert len(cols["time"]) == round(300 / case.step) + 1
    assert cols["receiver.north"][0] == case.receiver["north"]
    assert cols["tanker.airspeed"][0] == case.tanker["airspeed"]
    assert all(math.isfinite(v) for col in cols.values() for v in col)

    declared, final = container.rendezvous(case, cols)
    # the master's Fig. 2 run (fmi engine, Jacobi): the session's, conftest
    assert (fig2_api_run.engine, repr(fig2_api_run.case)) == ("fmi", repr(case))
    ref = fig2_api_run.result
    print(f"\ncontainer FMU: rendezvous at {declared} s, final distance "
          f"{final['distance'] / FT:.3f} ft; master: {ref.time} s")
    assert declared is not None
    assert final["distance"] < 19.0 * FT                    # the note's end state
    assert final["heading_error"] < math.radians(0.01)
    assert final["airspeed_error"] < 0.7 * FT
    # the container's first step sees the instances' outputs as they were before
    # exitInitializationMode (see the README); from then on it is the master's
    # Jacobi coupling, and it meets the tanker within a second or so of the master
    assert ref.rendezvous and abs(declared - ref.time) < 0.02 * ref.time
