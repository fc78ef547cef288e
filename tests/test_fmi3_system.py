"""The whole system on the FMI 3.0 builds of the FMUs (fmpy's FMU3Slave): the same
results as on the FMI 2.0 builds, row for row, bit for bit, through ``rendezvous run
--fmi-version 3`` (Fig. 2 to rendezvous, results.csv byte for byte), the Python API's
``fmi_version=3`` (6-DOF, Table 2 on the Python loop, a datalink), ``export-ssp`` with
``run-ssp`` and a campaign.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import cosim
from cosim import scenario
from cosim.campaigns import campaign, runner as case_runner, store
from campaign_support import heading_campaign
from test_fmi3_master import columns_of, fmu_dir, invoke, short  # noqa: F401 (fmu_dir: a fixture)

#: summary.json / cases.csv fields that differ from one run of the same case to the next
TIMING = ("wall_time_s", "real_time_factor", "cpu_time_s", "worker")


# --- the whole system in FMI 3.0 ----------------------------------------------------------
def test_fig2_in_fmi3_writes_the_fmi2_results_csv_byte_for_byte(fmu_dir, tmp_path,
                                                                 fig2_cli_run):
    code2, _, run2 = fig2_cli_run
    code3, out = invoke("run", "fig2", "--fmi-version", "3", "--fmus", fmu_dir, "--out",
                        tmp_path / "run3", "--quiet")
    assert code2 == code3 == 0, out
    assert (tmp_path / "run3" / "results.csv").read_bytes() == \
        (run2 / "results.csv").read_bytes()
    s2, s3 = (json.loads((d / "summary.json").read_text()) for d in (run2, tmp_path / "run3"))
    assert {k: v for k, v in s3.items() if k not in TIMING} == \
        {k: v for k, v in s2.items() if k not in TIMING}
    assert s3["rendezvous"] is True and s3["time_s"] == 229.1125


def test_the_6dof_fig2_in_fmi3_gives_the_fmi2_rows(fmu_dir, monkeypatch):
    case = short("fig2", 15.0, plant="jsbsim")
    assert columns_of(case, fmu_dir, 3, "c", monkeypatch) == \
        columns_of(case, fmu_dir, 2, "c", monkeypatch)


def test_table2_in_fmi3_on_the_python_loop_gives_the_fmi2_rows_of_the_c_loop(fmu_dir,
                                                                              monkeypatch):
    case = short("table2_square", 40.0)
    assert columns_of(case, fmu_dir, 3, "python", monkeypatch) == \
        columns_of(case, fmu_dir, 2, "c", monkeypatch)


def test_the_api_flies_fmi3_with_a_datalink(fmu_dir):
    sc = tomllib_fig2()
    sc["simulation"]["stop_time_s"] = 20.0
    sc["datalink"] = {"latency_s": 0.5, "rate_hz": 10.0, "loss_nd": 0.1}
    runs = [cosim.run(sc, fmu_dir=fmu_dir, build=False, fmi_version=v) for v in (2, 3)]
    assert runs[0].error is None and runs[1].error is None
    assert runs[1].series.tobytes() == runs[0].series.tobytes()
    assert runs[1].units == runs[0].units


def tomllib_fig2() -> dict:
    import tomllib
    return tomllib.loads((Path(scenario.SCENARIO_DIR) / "fig2.toml").read_text())


def test_export_ssp_writes_the_fmi3_builds_and_run_ssp_flies_them(fmu_dir, tmp_path,
                                                                   fig2_cli_run):
    code, out = invoke("export-ssp", "fig2", "--fmi-version", "3", "--fmus", fmu_dir,
                       "--out", tmp_path / "s.ssp")
    assert code == 0, out
    with zipfile.ZipFile(tmp_path / "s.ssp") as z:
        fmus = sorted(n for n in z.namelist() if n.endswith(".fmu"))
        ssd = z.read("SystemStructure.ssd").decode()
    assert fmus == [f"resources/{n}Fmi3.fmu" for n in
                    sorted(("FlightPlan", "PointMassAircraft", "RendezvousGuidance",
                            "WindField"))]
    assert "Float64" not in ssd and "<ssc:Real" in ssd      # SSP 1.0's type names
    code, out = invoke("run-ssp", tmp_path / "s.ssp", "--out", tmp_path / "ssp", "--quiet",
                       "--stop-time", "10")
    assert code == 1, out       # no rendezvous within 10 s
    rows = (tmp_path / "ssp" / "results.csv").read_text().splitlines()
    full = (fig2_cli_run[2] / "results.csv").read_text().splitlines()
    assert len(rows) == 801 + 1 and rows == full[:len(rows)]


CAMPAIGN = heading_campaign("fmi3", samples=2, stop_time_s=10.0, heading_deg=(0.0, 360.0),
                            seed=5)


def test_a_campaign_in_fmi3_gives_the_rows_of_fmi2(fmu_dir, tmp_path):
    camp_file = tmp_path / "camp.toml"
    camp_file.write_text(CAMPAIGN)
    code, out = invoke("sweep", camp_file, "--fmi-version", "3", "--fmus", fmu_dir,
                       "--workers", "1", "--out", tmp_path / "out", "--quiet", "--worst", "0")
    assert code == 1, out       # no rendezvous within 10 s
    camp = campaign.load(camp_file)
    rows3 = store.CasesFile(tmp_path / "out" / "cases.csv", store.columns(camp)).read()
    fmi2 = case_runner.CaseRunner(case_runner.fmu_bundle(fmu_dir))
    try:
        rows2 = {i: fmi2.run(i, camp.case(i).scenario) for i in range(camp.n_cases)}
    finally:
        fmi2.close()
    assert len(rows3) == camp.n_cases == 2
    for i in rows2:
        assert rows3[i]["error"] is None
        for k, v in rows2[i].items():
            if k not in TIMING and k in rows3[i]:
                assert rows3[i][k] == v or (v != v and rows3[i][k] != rows3[i][k]), k
