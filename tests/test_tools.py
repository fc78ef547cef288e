"""Smoke tests of the measurement and research scripts in ``tools/`` (not installed,
not imported by anything installed): each runs on a small case and its output is
checked, so that a change in the product that breaks a tool fails here."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from campaign_support import heading_campaign

pytest.importorskip("fmpy")

TOOLS = Path(__file__).resolve().parents[1] / "tools"
SCRIPT = TOOLS / "stress_fmu_processes.py"


def run_tool(name, *args, timeout=600):
    proc = subprocess.run([sys.executable, str(TOOLS / name), *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


def test_ten_stress_processes_on_the_built_fmus_do_not_abort(fmus, tmp_path):
    fmu_dir = next(iter(fmus.values())).path.parent
    out = tmp_path / "stress.json"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--fmus", str(fmu_dir), "-n", "10",
                           "--no-progress", "--json", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert out.is_file(), proc.stdout[-2000:] + proc.stderr[-2000:]
    summary = json.loads(out.read_text())
    assert summary["processes"] == 10
    assert summary["total"].get("abort", 0) == 0, proc.stdout[-3000:]
    # every case's bad parameter was reported, and every process exited 0
    assert summary["total"]["rejected"] == 10, proc.stdout[-3000:]
    assert summary["exit_codes"] == {"0": 10}, proc.stdout[-3000:]
    assert proc.returncode == 0
    assert "total" in proc.stdout and "abort" in proc.stdout


def test_ablation_baseline_and_one_revert_on_fig2(tmp_path):
    out = tmp_path / "ablation.json"
    text = run_tool("ablation.py", "--cases", "fig2", "--variants", "baseline", "euler_adaptation",
                    "--processes", "1", "--json", out)
    data = json.loads(out.read_text())
    by_key = {v["key"]: v for v in data["variants"]}
    assert set(by_key) == {"baseline", "euler_adaptation"}
    base = by_key["baseline"]["results"][0]
    assert base["case"] == "fig2" and base["rendezvous"]
    # the revert took effect: its replaced equation was called, and changed results
    rev = by_key["euler_adaptation"]["results"][0]
    assert sum(rev["patch_calls"].values()) > 0
    assert rev["final_distance_ft"] != base["final_distance_ft"]
    assert "baseline" in text


def test_phases_measures_the_join_and_the_closing_per_configuration(tmp_path):
    out = tmp_path / "phases.json"
    text = run_tool("phases.py", "--scenarios", "table2_square_calibrated", "--plant",
                    "point-mass", "--configs", "baseline", "stopping_fraction=0.05",
                    "--json", out)
    base, low = json.loads(out.read_text())
    assert (base["config"], low["config"]) == ("baseline", "stopping_fraction=0.05")
    for r in (base, low):
        assert r["plant"] == "point-mass" and r["join_s"] > 30.0
        assert r["closing_s"] == pytest.approx(r["time_s"] - r["join_s"])
    # a tighter stopping-distance bound lets the receiver close more slowly
    assert low["join_excess_fps"] < base["join_excess_fps"]
    assert low["closing_s"] > base["closing_s"]
    assert "join, s" in text and "rho = 0.05" in text


def test_bench_fmu_step_prints_a_per_step_cost(fmus):
    fmu_dir = next(iter(fmus.values())).path.parent
    text = run_tool("bench_fmu_step.py", "--fmus", fmu_dir, "--steps", 200)
    assert "RendezvousGuidance: 200 steps x 5 repeats" in text and " us, median " in text


def test_paper_results_draws_the_plants_figure(tmp_path):
    png = tmp_path / "fig.png"
    text = run_tool("paper_results.py", "--figure", "fig2", "--out", png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "point mass" in text and "6-DOF" in text and "rendezvous" in text


def test_bench_sweep_runs_a_tiny_campaign(fmus):
    fmu_dir = next(iter(fmus.values())).path.parent
    text = run_tool("bench_sweep.py", "--cases", 2, "--stop-time", 5, "--workers", "1",
                    "--repeat", 1, "--fmus", fmu_dir)
    assert "sweep benchmark: 2 cases x 5 s simulated each" in text, text
    assert "every run gave the same results: yes; case errors: 0" in text, text
    row = next(line.split() for line in text.splitlines() if line.split()[:1] == ["1"])
    assert float(row[1]) > 0 and float(row[2]) > 0      # wall time, sim-s per wall-s


def test_bench_campaign_runs_the_first_cases_and_reports_the_rate(fmus, tmp_path):
    """On a two-case campaign of 5 s cases: the cases' rate and CPU, the load; the
    projection is printed for the envelope only."""
    fmu_dir = next(iter(fmus.values())).path.parent
    camp = tmp_path / "tiny.toml"
    camp.write_text(heading_campaign("tiny", samples=2, stop_time_s=5.0,
                                     heading_deg=(0.0, 360.0), seed=3))
    text = run_tool("bench_campaign.py", "--campaign", camp, "--cases", 2, "--workers", 1,
                    "--fmus", fmu_dir)
    assert "campaign tiny: first 2 of 2 cases on 1 worker(s)" in text, text
    assert "2 cases, 10 s simulated in" in text and "0 case error(s)" in text, text
    assert text.count("load average") == 2 and "projection" not in text, text


def test_envelope_cases_runs_the_campaigns_own_cases_in_process(tmp_path):
    import csv

    from cosim.campaigns import campaign
    out = tmp_path / "cases.csv"
    proc = subprocess.run([sys.executable, str(TOOLS / "envelope_cases.py"), "--cases", "55",
                           "--stop-time", "5", "--turnback", "off", "--csv", str(out),
                           "--tracks", str(tmp_path / "tracks")],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1, proc.stderr[-3000:]     # 5 s: not met, and says so
    assert "0/1 met" in proc.stdout
    (row,) = list(csv.DictReader(out.open()))
    spec = campaign.load("envelope").case(55)
    assert row["case"] == "55" and row["rendezvous"] == "False"
    assert float(row["receiver.range_nmi"]) == spec.inputs["receiver.range_nmi"]
    assert float(row["turnback_s"]) == 0.0
    assert (tmp_path / "tracks" / "case_55.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = subprocess.run([sys.executable, str(TOOLS / "envelope_cases.py"), "--cases", "500"],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode != 0 and "the campaign has cases 0-499" in bad.stderr


def test_datalink_study_tables_and_plots_its_runs(tmp_path):
    """--plot-only on a small runs.csv: the table counts, the four figures are PNGs."""
    sys.path.insert(0, str(TOOLS))
    try:
        import datalink_study
    finally:
        sys.path.remove(str(TOOLS))
    rows = []
    for axis, value, case, met in [("default", 0.0, 0, True), ("default", 0.0, 1, True),
                                   ("latency_s", 5.0, 0, True), ("latency_s", 5.0, 1, False),
                                   ("rate_hz", 1.0, 0, True), ("loss_nd", 0.5, 0, False),
                                   ("loss_nd_outage_5s", 0.3, 0, False),
                                   ("noise_x", 30.0, 0, False)]:
        rows.append({"axis": axis, "value": value, "case": case, "rendezvous": True,
                     "time_s": 700.0, "final_distance_ft": 1.0 if met else 30.0,
                     "final_heading_error_deg": 0.001, "final_airspeed_error_fps": 0.01,
                     "end_state_met": met, "holds_s": 0.2, "error": "", "wall_s": 1.0})
    import csv
    with (tmp_path / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, datalink_study.FIELDS)
        w.writeheader()
        w.writerows(rows)
    text = run_tool("datalink_study.py", "--plot-only", "--out", tmp_path, "--docs", tmp_path)
    assert "| latency_s = 5 | 2 | 2 | 1 |" in text and "| default link | 2 | 2 | 2 |" in text
    for name in ("latency", "rate", "loss", "noise_x"):
        assert (tmp_path / f"datalink_{name}.png").read_bytes()[:4] == b"\x89PNG"
