"""The 6-DOF plant: plant_models.jsbsim_aircraft (JSBSim f16 and 737 with the
inner-loop autopilot), measured as the issue asks, and its behaviour as a
component (quiet, no ports, no files, independent instances, exact state)."""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

jsbsim = pytest.importorskip("jsbsim")

from plant_models.jsbsim_aircraft import (FT, MODEL_PATCHES, OUTPUT_KEYS,  # noqa: E402
                                          JSBSimAircraft, prepare_model)

H = 1.0 / 80.0
DEG = math.pi / 180.0
START = {"f16": 750.0, "737": 670.0}       # ft/s, the note's receiver and tanker speeds


def fly(ac, seconds, rate=0.0, accel=0.0, wind=(0.0, 0.0)):
    out = []
    t0 = ac.time
    for k in range(round(seconds / H)):
        r = rate(t0 + k * H) if callable(rate) else rate
        a = accel(t0 + k * H) if callable(accel) else accel
        ac.step(r, a, wind[0], wind[1], H)
        out.append((ac.time, ac.outputs()))
    return out


# ------------------------------------------------------------------- measured
@pytest.mark.parametrize("model", ["f16", "737"])
def test_two_deg_per_s_turns_track_the_rate_hold_altitude_and_stay_coordinated(model):
    v = START[model] * FT
    ac = JSBSimAircraft(model, airspeed=v, altitude=25000.0 * FT)
    rate = 2.0 * DEG
    run = fly(ac, 10.0)
    run += fly(ac, 60.0, rate)            # right turn ...
    run += fly(ac, 60.0, -rate)           # ... reversed into a left turn
    run += fly(ac, 30.0)                  # ... and rolled out
    errors = []
    for t0, t1, cmd in ((40.0, 70.0, rate), (100.0, 130.0, -rate), (150.0, 160.0, 0.0)):
        errors.append(max(abs(o["turn_rate"] - cmd) for t, o in run if t0 < t <= t1))
    altitude = max(abs(o["altitude"] - 25000.0 * FT) for _, o in run)
    beta = max(abs(o["beta"]) for _, o in run)
    print(f"\n{model}: heading-rate error after settling "
          f"{', '.join(f'{e / DEG:.4f}' for e in errors)} deg/s; altitude deviation "
          f"{altitude / FT:.1f} ft; sideslip {beta / DEG:.3f} deg; bank in the turn "
          f"{run[round(69.0 / H)][1]['bank'] / DEG:.1f} deg")
    assert max(errors) < 0.05 * DEG
    assert altitude < 20.0 * FT
    assert beta < 0.5 * DEG
    # a coordinated level turn at 2 deg/s banks by about atan(V psi_dot / g)
    bank = run[round(69.0 / H)][1]["bank"]
    assert bank == pytest.approx(math.atan(v * rate / 9.80665), abs=2.0 * DEG)


def test_f16_tracks_speed_changes_between_600_and_800_fps():
    ac = JSBSimAircraft("f16", airspeed=700.0 * FT, altitude=24000.0 * FT)
    a = 2.0 * FT
    plan = [(0.0, 5.0, 0.0), (5.0, 60.0, a), (60.0, 70.0, 0.0), (70.0, 175.0, -a),
            (175.0, 185.0, 0.0), (185.0, 240.0, a)]
    ref = 700.0 * FT
    worst = 0.0
    for t0, t1, accel in plan:
        for _ in range(round((t1 - t0) / H)):
            ac.step(0.0, accel, 0.0, 0.0, H)
            ref = min(max(ref + accel * H, 600.0 * FT), 800.0 * FT)
            worst = max(worst, abs(ac.outputs()["airspeed"] - ref))
        if t0 == 5.0:
            assert ac.outputs()["airspeed"] == pytest.approx(800.0 * FT, abs=3.0 * FT)
        if t0 == 70.0:
            assert ac.outputs()["airspeed"] == pytest.approx(600.0 * FT, abs=3.0 * FT)
    print(f"\nf16 speed tracking: worst |airspeed - reference| {worst / FT:.2f} ft/s")
    assert worst < 3.0 * FT
    assert ac.outputs()["throttle"] < 0.99         # no afterburner needed


# --------------------------------------------------------------- frame, outputs
def test_both_aircraft_share_one_north_east_frame():
    a = JSBSimAircraft("f16", north=3000.0, east=-11000.0, heading=0.0, airspeed=228.6,
                       altitude=7315.2)
    b = JSBSimAircraft("737", north=0.0, east=0.0, heading=math.pi / 2, airspeed=204.2)
    oa, ob = a.outputs(), b.outputs()
    assert oa["north"] == pytest.approx(3000.0, abs=1e-6)
    assert oa["east"] == pytest.approx(-11000.0, abs=1e-6)
    assert ob["north"] == pytest.approx(0.0, abs=1e-6) and ob["east"] == pytest.approx(0.0, abs=1e-6)
    ra, rb = fly(a, 20.0), fly(b, 20.0)
    # straight flight: the positions advance by the integrated ground velocity
    for run, start, axis in ((ra, oa, "north"), (rb, ob, "east")):
        moved = run[-1][1][axis] - start[axis]
        flown = sum(o[f"v_{axis}"] for _, o in run) * H
        assert moved == pytest.approx(flown, rel=2e-4)
    assert set(OUTPUT_KEYS) == set(ra[-1][1])


def test_heading_is_the_air_relative_course_and_yaw_is_psi():
    ac = JSBSimAircraft("737", heading=0.3, airspeed=204.2, wind_north=10.0, wind_east=-5.0)
    o = ac.outputs()
    assert o["heading"] == pytest.approx(0.3, abs=1e-4)
    # trimmed in the air mass: the ground velocity is airspeed along heading + wind
    assert o["v_north"] == pytest.approx(o["airspeed"] * math.cos(o["heading"]) + 10.0, abs=0.05)
    assert o["v_east"] == pytest.approx(o["airspeed"] * math.sin(o["heading"]) - 5.0, abs=0.05)
    run = fly(ac, 5.0, 1.0 * DEG, wind=(10.0, -5.0))
    o = run[-1][1]
    course = math.atan2(o["v_east"] + 5.0, o["v_north"] - 10.0)
    assert o["heading"] == pytest.approx(course, abs=1e-12)
    assert o["yaw"] != o["heading"]


# ----------------------------------------------------------- clean component
def _socket_count() -> int:
    """Open sockets of this process (Linux)."""
    count = 0
    for fd in os.listdir("/proc/self/fd"):
        try:
            count += os.readlink(f"/proc/self/fd/{fd}").startswith("socket:")
        except OSError:          # the listing's own descriptor, closed meanwhile
            pass
    return count


def test_quiet_no_ports_no_files_and_the_installed_models_untouched(tmp_path, monkeypatch,
                                                                   capfd):
    root = Path(jsbsim.get_default_root_dir()) / "aircraft"
    digest = {m: hashlib.sha256((root / m / f"{m}.xml").read_bytes()).hexdigest()
              for m in ("f16", "737")}
    work = tmp_path / "cwd"
    work.mkdir()
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    sockets = _socket_count()
    # two stock 737s would both bind TCP 5137: the second would fail
    planes = [JSBSimAircraft("737", airspeed=204.2), JSBSimAircraft("737", airspeed=204.2),
              JSBSimAircraft("f16", airspeed=228.6)]
    for p in planes:
        fly(p, 2.0, 1.0 * DEG)
    assert _socket_count() == sockets
    captured = capfd.readouterr()
    assert captured.out == "" and captured.err == ""
    assert list(work.iterdir()) == []
    assert list(scratch.iterdir()) == []          # the patched copies are gone already
    for p in planes:
        p.close()
    for m in ("f16", "737"):
        assert hashlib.sha256((root / m / f"{m}.xml").read_bytes()).hexdigest() == digest[m]


def test_run_time_patches_are_applied_to_the_copy(tmp_path):
    for model in ("f16", "737"):
        dest = tmp_path / model
        prepare_model(model, dest)
        top = ET.parse(dest / "aircraft" / model / f"{model}.xml").getroot()
        assert [c.tag for c in top if c.tag in ("input", "output")] == []
    top = ET.parse(tmp_path / "f16" / "aircraft" / "f16" / "f16.xml").getroot()
    (tag, name), = MODEL_PATCHES["f16"]
    pid = [e for e in top.iter(tag) if e.get("name") == name]
    assert len(pid) == 1 and pid[0].find("output") is None
    stock = ET.parse(Path(jsbsim.get_default_root_dir()) / "aircraft" / "737" / "737.xml")
    assert len([c for c in stock.getroot() if c.tag == "input"]) == 2     # what was removed


def test_two_instances_are_independent_and_runs_repeat_bit_for_bit():
    a = JSBSimAircraft("f16", airspeed=228.6)
    b = JSBSimAircraft("f16", airspeed=228.6)
    fly(a, 5.0, 2.0 * DEG, 0.3)
    assert b.outputs() == JSBSimAircraft("f16", airspeed=228.6).outputs()   # b untouched
    rb = fly(b, 5.0, 2.0 * DEG, 0.3)
    assert rb[-1][1] == a.outputs()
    a.reset()
    ra = fly(a, 5.0, 2.0 * DEG, 0.3)
    assert ra == rb


def test_state_is_restored_exactly_by_replay():
    ac = JSBSimAircraft("737", airspeed=204.2, wind_north=5.0)
    fly(ac, 3.0, 1.0 * DEG, 0.2, wind=(6.0, 1.0))
    saved = ac.get_state()
    saved = {**saved, "inputs": list(saved["inputs"])}
    at_save = ac.outputs()
    later = fly(ac, 3.0, -1.0 * DEG, -0.1, wind=(4.0, 0.0))
    ac.set_state(saved)                       # back in time: rebuilt and replayed
    assert ac.outputs() == at_save
    assert fly(ac, 3.0, -1.0 * DEG, -0.1, wind=(4.0, 0.0)) == later
    other = JSBSimAircraft("737", airspeed=204.2)          # another instance, calm start
    other.set_state(saved)
    assert other.outputs() == at_save
    with pytest.raises(ValueError, match="not a state"):
        other.set_state({"steps": 3})


# ------------------------------------------------------------------- errors
def test_unknown_model_invalid_parameters_and_trim_failure_are_clear_errors():
    with pytest.raises(ValueError, match=r"'kc135' is not a bundled JSBSim model.*737.*f16"):
        JSBSimAircraft("kc135")
    with pytest.raises(ValueError, match=r"airspeed = 300.0 is out of range"):
        JSBSimAircraft("f16", airspeed=300.0)
    with pytest.raises(ValueError, match="rate = 0.0"):
        JSBSimAircraft("f16", rate=0.0)
    with pytest.raises(ValueError, match="unknown autopilot gain"):
        JSBSimAircraft("f16", gains={"bank_maxx": 0.5})
    with pytest.raises(ValueError, match="bank_rate_max = -1.0 is out of range"):
        JSBSimAircraft("f16", gains={"bank_rate_max": -1.0})
    with pytest.raises(ValueError, match=r"trim failed for the 737 at altitude 65617 ft"):
        JSBSimAircraft("737", altitude=20000.0, airspeed=200.0)


def test_bad_steps_are_rejected_without_changing_the_state():
    ac = JSBSimAircraft("f16", airspeed=228.6)
    before = ac.outputs()
    with pytest.raises(ValueError, match="not a whole number of JSBSim steps"):
        ac.step(0.0, 0.0, 0.0, 0.0, 1.0 / 120.0)
    with pytest.raises(ValueError, match="heading_rate_cmd = nan"):
        ac.step(math.nan, 0.0, 0.0, 0.0, H)
    assert ac.outputs() == before and ac.get_state()["steps"] == 0
    ac.step(0.0, 0.0, 0.0, 0.0, 2 * H)            # 4 JSBSim steps at 160 Hz
    assert ac.time == pytest.approx(2 * H)
