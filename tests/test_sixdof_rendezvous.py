"""Rendezvous with the 6-DOF plant (JSBSim f16 receiver, 737 tanker): the note's
Fig. 2 and Table 2 starts in wind, the FMU system against the in-process
reference, and ``rendezvous run --plant jsbsim``."""

from __future__ import annotations

import csv
import dataclasses
import json

import pytest
from click.testing import CliRunner

pytest.importorskip("jsbsim")

from cosim import cli, reference, scenario, system  # noqa: E402
from cosim.units import DEG, FPS, FT  # noqa: E402

STARTS = ("fig2", "table2_square", "table2_diamond", "table2_circle")


def six_dof(name):
    return dataclasses.replace(scenario.load(name).case, plant="jsbsim")


def check_end_state(name, res):
    f = res.final
    print(f"\n{name}, 6-DOF: rendezvous at {res.time:.2f} s, final distance "
          f"{f['distance'] / FT:.3f} ft, heading error {f['heading_error'] / DEG:.4f} deg, "
          f"airspeed error {f['airspeed_error'] / FPS:.3f} ft/s, real-time factor "
          f"{res.real_time_factor:.0f}")
    assert res.error is None
    assert res.rendezvous
    assert f["distance"] / FT < 19.0
    assert f["heading_error"] / DEG < 0.01
    assert f["airspeed_error"] / FPS < 0.7


@pytest.fixture(scope="module")
def fig2_reference():
    """The in-process 6-DOF Fig. 2 run, every step recorded: simulated once for the
    end-state test and the FMU comparison."""
    return reference.simulate_in_process(six_dof("fig2"))


@pytest.mark.parametrize("name", STARTS)
def test_the_note_starts_in_wind_meet_the_published_end_state_in_6dof(name, request):
    case = six_dof(name)
    if name == "fig2":   # the shared run, all steps recorded: every 400th (and the last) kept
        res = request.getfixturevalue("fig2_reference")
        n = len(res.columns["time"])
        keep = [i for i in range(n) if i % 400 == 0 or i == n - 1]
        cols = {k: [v[i] for i in keep] for k, v in res.columns.items()}
    else:
        res = reference.simulate_in_process(case, record_every=400)
        cols = res.columns
    check_end_state(name, res)
    # both aircraft held their altitudes (1,000 ft apart) and flew coordinated
    for who, alt in (("receiver", case.receiver_altitude), ("tanker", case.tanker_altitude)):
        assert max(abs(h - alt) for h in cols[f"{who}.altitude"]) < 30.0 * FT
        assert max(abs(b) for b in cols[f"{who}.beta"]) < 1.0 * DEG
    assert case.tanker_altitude - case.receiver_altitude == pytest.approx(1000.0 * FT)


def test_the_sideslip_has_no_step_jump_in_the_first_10_s(fig2_reference):
    """Every row of the first 10 s, none skipped: each aircraft starts trimmed in the
    wind at its position and flies its first step in that wind, with the guidance's
    commands for the initial states, so the sideslip neither jumps at the first step
    nor anywhere after (with the first step in the wind at the origin it was 4.44 deg
    at t = 0.0125 s and -0.016 deg at the next step)."""
    cols = fig2_reference.columns
    rows = [k for k, t in enumerate(cols["time"]) if t <= 10.0]
    assert len(rows) == 801                 # 80 Hz, t = 0 included
    for who in ("receiver", "tanker"):
        beta = [cols[f"{who}.beta"][k] for k in rows]
        assert max(abs(b) for b in beta) < 0.2 * DEG, who
        assert max(abs(b1 - b0) for b0, b1 in zip(beta, beta[1:])) < 0.01 * DEG, who


@pytest.fixture(scope="module")
def fmu_dir(fmus, tmp_path_factory):
    """The session's FMUs (conftest), stamped with the sources' fingerprint: not built again."""
    from fmu_support import prebuilt_fmu_dir

    return prebuilt_fmu_dir(fmus, tmp_path_factory.mktemp("sixdof") / "fmus")


def test_the_fmu_system_reproduces_the_reference_in_6dof(fmu_dir, fig2_reference):
    case = six_dof("fig2")
    fmi = system.simulate_fmus(case, fmu_dir)
    ref = fig2_reference
    check_end_state("fig2 (FMUs)", fmi)
    assert fmi.steps == ref.steps and fmi.time == ref.time
    assert fmi.columns == ref.columns                     # bit for bit
    assert "receiver.altitude" in fmi.columns and "tanker.throttle" in fmi.columns
    comps = {c.name: c for c in system.components(case, fmu_dir)}
    assert comps["receiver"].fmu.name == comps["tanker"].fmu.name == "JSBSimAircraft.fmu"
    assert (comps["receiver"].parameters["aircraft"], comps["tanker"].parameters["aircraft"]) == (1, 2)


def test_rendezvous_run_plant_jsbsim_with_compare(fmu_dir, tmp_path):
    out = tmp_path / "fig2_6dof"
    res = CliRunner().invoke(cli.main, ["run", "fig2", "--plant", "jsbsim", "--engine",
                                        "reference", "--compare", "--quiet", "--fmus",
                                        str(fmu_dir), "--out", str(out)],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plant"] == "jsbsim" and summary["rendezvous"] is True
    with open(out / "results.csv") as fh:
        header = next(csv.reader(fh))
    for col in ("receiver_altitude_ft", "tanker_bank_deg", "receiver_beta_deg",
                "tanker_throttle_nd", "receiver_alpha_deg", "receiver_pitch_deg",
                "tanker_yaw_deg"):
        assert col in header
    assert (out / "pointmass_vs_6dof.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "compared with: point mass" in res.output


def test_scenario_plant_key_selects_the_6dof_plant(tmp_path):
    lines = (scenario.SCENARIO_DIR / "fig2.toml").read_text().splitlines()
    lines = [line.replace('plant = "point-mass"', 'plant = "jsbsim"') for line in lines
             if not line.startswith("altitude_ft = 24000.0")]
    text = "\n".join(lines) + "\n"
    assert "24000" not in text and 'plant = "jsbsim"' in text
    path = tmp_path / "six.toml"
    path.write_text(text.replace("altitude_ft = 25000.0", "altitude_ft = 20000.0"))
    sc = scenario.load(path)
    assert sc.plant == sc.case.plant == "jsbsim"
    # without its own altitude the receiver flies 1,000 ft below the tanker
    assert sc.case.tanker_altitude == pytest.approx(20000.0 * FT)
    assert sc.case.receiver_altitude == pytest.approx(19000.0 * FT)
    assert sc.receiver_altitude_ft == 19000.0
