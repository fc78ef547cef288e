"""The ``rendezvous`` command line: outputs, exit codes, errors, determinism."""

import csv
import json
import shutil

import pytest
from click.testing import CliRunner

from cosim import cli, system


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli_fmus")
    system.ensure_fmus(out)
    return out


def invoke(*args):
    return CliRunner().invoke(cli.main, [str(a) for a in args], catch_exceptions=False)


def test_run_writes_all_outputs_and_exits_0_on_rendezvous(fmu_dir, tmp_path):
    out = tmp_path / "fig2"
    res = invoke("run", "--quiet", "--fmus", fmu_dir, "--out", out)
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"scenario", "plant", "rendezvous", "time_s", "sim_time_s",
                            "final_distance_ft", "final_heading_error_deg",
                            "final_airspeed_error_fps", "min_distance_ft", "steps",
                            "wall_time_s", "real_time_factor", "error"}
    assert summary["scenario"] == "Fig. 2" and summary["rendezvous"] is True
    assert summary["error"] is None and summary["final_distance_ft"] < 19.0
    with open(out / "results.csv") as fh:
        header = next(csv.reader(fh))
    assert header[0] == "time_s"
    units = ("_ft", "_fps", "_deg", "_dps", "_fps2", "_s", "_nd")
    assert all(h.endswith(units) for h in header), header
    assert "receiver_north_ft" in header and "guidance_heading_rate_cmd_dps" in header
    for png in ("trajectory.png", "controls.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "rendezvous" in res.output and "final distance, ft" in res.output


def test_same_scenario_gives_a_byte_identical_results_file(fmu_dir, tmp_path):
    scen = tmp_path / "short.toml"
    text = (system.Path(cli.scenario_mod.SCENARIO_DIR) / "fig2.toml").read_text()
    scen.write_text(text.replace("stop_time_s = 2000.0", "stop_time_s = 40.0"))
    a = invoke("run", scen, "--quiet", "--fmus", fmu_dir, "--out", tmp_path / "a")
    b = invoke("run", scen, "--quiet", "--fmus", fmu_dir, "--out", tmp_path / "b")
    assert a.exit_code == b.exit_code == 1      # stop time reached without rendezvous
    assert (tmp_path / "a/results.csv").read_bytes() == (tmp_path / "b/results.csv").read_bytes()
    assert json.loads((tmp_path / "a/summary.json").read_text())["rendezvous"] is False


@pytest.mark.parametrize("edit, message", [
    (("heading_deg = 90.0", "heading_dg = 90.0"), "unknown key 'receiver.heading_dg'; did you mean 'heading_deg'"),
    (("airspeed_fps = 750.0", "airspeed_fps = 900.0"), "'receiver.airspeed_fps' = 900.0 is out of range: must be in [600, 800]"),
    (("step_s = 0.0125", "step_s = -1"), "'simulation.step_s' = -1 is out of range"),
    (("north_fps = [40.0, -40.0,", "north_fps = [40.0,"), "north_values has 6 entries but east_breakpoints has 7"),
    (('plant = "point-mass"', 'plant = "rigid"'), "'simulation.plant' = 'rigid' is not allowed"),
])
def test_invalid_scenario_exits_2_naming_key_value_and_range(tmp_path, edit, message):
    text = (system.Path(cli.scenario_mod.SCENARIO_DIR) / "fig2.toml").read_text()
    assert edit[0] in text
    scen = tmp_path / "bad.toml"
    scen.write_text(text.replace(edit[0], edit[1], 1))
    res = CliRunner().invoke(cli.main, ["run", str(scen), "--quiet"])
    assert res.exit_code == 2
    assert message in res.output


def test_unknown_scenario_name_suggests_a_shipped_one():
    res = CliRunner().invoke(cli.main, ["run", "table2_sqare", "--quiet"])
    assert res.exit_code == 2 and "did you mean 'table2_square'" in res.output


def test_fmu_failure_exits_3_with_log_and_partial_results(fmu_dir, tmp_path, monkeypatch):
    real = system.components

    def broken(case, fmu_dir_, **kw):      # an FMU that rejects its parameters
        comps = real(case, fmu_dir_, **kw)
        comps[0].parameters["accel_max"] = 0.0
        return comps

    monkeypatch.setattr(system, "components", broken)
    out = tmp_path / "fail"
    res = invoke("run", "--quiet", "--fmus", fmu_dir, "--out", out)
    assert res.exit_code == 3
    summary = json.loads((out / "summary.json").read_text())
    assert "guidance" in summary["error"] and "accel_max = 0.0" in summary["error"]
    assert (out / "results.csv").read_text().count("\n") == 2     # header + t = 0


def test_ctrl_c_writes_partial_results(fmu_dir, tmp_path, monkeypatch):
    def interrupt(self, t, rng):
        if t >= 10.0:
            raise KeyboardInterrupt
    monkeypatch.setattr(cli._Progress, "__call__", interrupt)
    out = tmp_path / "int"
    res = invoke("run", "--fmus", fmu_dir, "--out", out)
    assert res.exit_code == 130
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"].startswith("interrupted") and summary["sim_time_s"] == 10.0
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 801


def test_missing_or_stale_fmus_are_built(tmp_path):
    from cosim import build
    every = len(build._select(None))      # a stale folder gets every FMU rebuilt
    d = tmp_path / "f"
    assert len(system.ensure_fmus(d)) == every >= 4
    assert system.ensure_fmus(d) == []
    (d / "WindField.fmu").unlink()
    assert [p.name for p in system.ensure_fmus(d)] == ["WindField.fmu"]
    (d / ".source-fingerprint").write_text("old\n")
    assert len(system.ensure_fmus(d)) == every


def test_bench_prints_both_timings(fmu_dir):
    res = invoke("bench", "--fmus", fmu_dir)
    assert res.exit_code == 0
    assert "in-process (no FMI)" in res.output and "FMUs + fmpy master" in res.output
    assert "results identical: yes" in res.output
