"""The calibration to the note's Table 2: the family of wind stand-ins (alternating airstreams) and its
campaign keys, the measure of the Fig. 5 transient (convergence onto the tanker's
flight path), and the calibrated scenarios against the note."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
import tomllib
from pathlib import Path

import pytest

from cosim import scenario
from cosim.campaigns import campaign
from cosim.campaigns.campaign import CampaignError
from cosim.units import FT
from plant_models import MAX_POINTS, WindProfile
from plant_models.wind import MIN_RAMP, airstream_table

TOOLS = Path(__file__).resolve().parents[1] / "tools"
sys.path.insert(0, str(TOOLS))
import calibrate  # noqa: E402  (tools/ is not installed; the test imports the script)

CALIBRATED = ("table2_square", "table2_diamond", "table2_circle")


# --- the wind family ------------------------------------------------------------------
def test_the_triangle_airstreams_are_todays_stand_in():
    shipped = tomllib.loads(scenario.resolve("table2_square").read_text())["wind"]
    bps, north = airstream_table(40.0, 100000.0, 0.0, 0.0, -100000.0, 200000.0)
    assert bps == shipped["east_ft"]
    assert north == shipped["north_fps"]


@pytest.mark.parametrize("shape", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("phase", [0.0, 77.0, 300.0])
def test_airstreams_peak_at_the_phase_and_repeat_every_wavelength(shape, phase):
    lam, a = 150000.0, 30.0
    bps, north = airstream_table(a, lam, phase, shape, -300000.0, 400000.0)
    w = WindProfile(bps, north)
    centre = lam * phase / 360.0
    assert w.at(0.0, centre)[0] == pytest.approx(a)
    assert w.at(0.0, centre + lam / 2)[0] == pytest.approx(-a)
    for e in (-123456.0, 0.0, 98765.0):
        assert w.at(0.0, e)[0] == pytest.approx(w.at(0.0, e + lam)[0], abs=1e-9)
    assert max(abs(v) for v in north) <= a + 1e-9
    # the shear (from +90 % to -90 % of the peak) is as wide as the shape says
    ramp = (1.0 - shape * (1.0 - MIN_RAMP)) * lam / 2
    e90 = [e / 1000.0 for e in range(int(centre), int(centre + lam / 2), 100)
           if abs(w.at(0.0, e / 1.0)[0]) <= 0.9 * a]
    assert len(e90) * 100.0 == pytest.approx(0.9 * ramp, abs=250.0)


def test_short_wavelengths_shrink_the_table_to_fit_the_fmu():
    bps, north = airstream_table(40.0, 30000.0, 0.0, 0.5, -300000.0, 400000.0)
    assert len(bps) <= MAX_POINTS and len(bps) == len(north)
    assert bps == sorted(bps) and bps[0] > -300000.0 and bps[-1] < 400000.0
    assert (bps[0] + bps[-1]) / 2 == pytest.approx(50000.0)


@pytest.mark.parametrize("args, match", [
    ((40.0, 0.0), "wavelength = 0.0"), ((40.0, 1e5, 0.0, 1.5), "shape = 1.5"),
    ((40.0, 1e5, 0.0, 0.0, 5.0, 5.0), "east_max = 5.0"), ((math.nan, 1e5), "strength"),
])
def test_airstream_arguments_out_of_range_are_named(args, match):
    with pytest.raises(ValueError, match=match):
        airstream_table(*args)


def test_airstream_keys_of_a_campaign_set_the_wind_table(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('base = "table2_square"\n[set]\n"wind.airstream_fps" = 20.0\n'
                    '"wind.wavelength_ft" = 200000.0\n"wind.phase_deg" = 45.0\n'
                    '"wind.shape_nd" = 0.5\n"wind.scale_nd" = 2.0\n')
    sc = campaign.load(path).case(0).scenario
    bps, north = airstream_table(20.0, 200000.0, 45.0, 0.5, *campaign.AIRSTREAM_SPAN_FT)
    assert sc["wind"]["east_ft"] == bps
    assert sc["wind"]["north_fps"] == [2.0 * v for v in north]     # scaled afterwards
    scenario.parse(sc)
    path.write_text('base = "table2_square"\n[set]\n"wind.airstream_fps" = 20.0\n')
    with pytest.raises(CampaignError, match="give also wind.wavelength_ft"):
        campaign.load(path)
    path.write_text('base = "table2_square"\n[set]\n"wind.airstream_fps" = 20.0\n'
                    '"wind.wavelength_ft" = -1.0\n"wind.phase_deg" = 0.0\n'
                    '"wind.shape_nd" = 0.0\n')
    with pytest.raises(CampaignError, match="wavelength = -1.0"):
        campaign.load(path)


def test_the_calibration_campaigns_expand():
    for name in ("calibration", "calibration_refine", "calibration_local",
                 "calibration_turn30", "calibration_turn30_local"):
        camp = campaign.load(name)
        spec = camp.case(camp.n_cases - 1)
        assert "wind.airstream_fps" in spec.inputs
        case = scenario.parse(spec.scenario).case
        if name.startswith("calibration_turn30"):
            # the note's turn from 30 s, its 6-DOF plant, rho moved in the case alone
            assert case.flight_plan.segments[0].start == 30.0
            assert case.plant == "jsbsim"
            assert case.guidance.stopping_fraction == spec.inputs["guidance.stopping_fraction"]


# --- the Fig. 5 transient: convergence onto the tanker's flight path -------------------
def _straight_tanker(offset_ft, track_deg=0.0):
    """Tanker north at 200 m/s from the origin; receiver 3 km behind, ``offset_ft(t)``
    east of the tanker's path, its ground track ``track_deg`` off the tanker's."""
    t = [0.5 * i for i in range(200)]
    v, trk = 200.0, math.radians(track_deg)
    return {"time": t, "tanker.north": [v * x for x in t], "tanker.east": [0.0] * len(t),
            "receiver.north": [v * x - 3000.0 for x in t],
            "receiver.east": [offset_ft(x) * FT for x in t],
            "receiver.v_north": [v * math.cos(trk)] * len(t),
            "receiver.v_east": [v * math.sin(trk)] * len(t)}


def test_convergence_is_the_first_time_on_the_tanker_path_along_its_track():
    cols = _straight_tanker(lambda x: 2000.0 - 20.0 * x)          # 500 ft at 75 s
    assert calibrate.convergence_time(cols) == 75.0
    assert calibrate.convergence_time(cols, after_s=80.0) == 80.5
    assert calibrate.convergence_time(cols, distance_ft=1000.0) == 50.0
    # crossing the path at 30 deg is not converging onto it
    assert math.isnan(calibrate.convergence_time(_straight_tanker(lambda x: 0.0, 30.0)))


def test_score_is_within_one_exactly_at_the_acceptance():
    t = calibrate.NOTE_TIMES_S
    ok = {s: 1.0999 * v for s, v in t.items()}
    assert calibrate.score(ok, 295.0 - 29.9)[1] < 1.0
    assert calibrate.score(dict(ok, circle=1.11 * t["circle"]), 295.0)[1] > 1.0
    assert calibrate.score(dict(ok, circle=math.nan), 295.0) == (math.inf, math.inf)


# --- the calibrated scenarios -----------------------------------------------------------
#: What `python tools/calibrate.py report --write` measured (docs/calibration.md quotes it).
PINS = json.loads(calibrate.PINS_PATH.read_text())


def _plants():
    return ["point-mass", pytest.param("jsbsim", marks=pytest.mark.skipif(
        importlib.util.find_spec("jsbsim") is None, reason="the 6-DOF plant needs jsbsim"))]


@pytest.fixture(scope="module")
def flown():
    """Every calibrated scenario flown once per plant, as the report flies it."""
    cache = {}

    def get(plant, name):
        if (plant, name) not in cache:
            cache[plant, name] = calibrate.fly_calibrated(name, plant)
        return cache[plant, name]
    return get


def test_todays_scenarios_are_not_the_calibrated_ones():
    for name in CALIBRATED:
        a = tomllib.loads(scenario.resolve(name).read_text())
        b = tomllib.loads(scenario.resolve(f"{name}_calibrated").read_text())
        assert a["receiver"] == b["receiver"]          # the note's start
        assert a["wind"] != b["wind"] and a["tanker"] != b["tanker"]
        # the note's turn "after 30 s", flown on the plant the note's times come from
        assert b["tanker"]["maneuver"][0]["start_s"] == 30.0
        assert b["simulation"]["plant"] == "jsbsim"


@pytest.mark.parametrize("plant", _plants())
@pytest.mark.parametrize("name", ["fig2", *CALIBRATED])
def test_calibrated_starts_meet_the_note_end_state_at_the_documented_times(flown, plant, name):
    got = flown(plant, name)
    assert got["rendezvous"]
    assert got["final_distance_ft"] < 19.0
    assert got["heading_error_deg"] < 0.01
    assert got["airspeed_error_fps"] < 0.7
    pin = PINS[plant][name]
    # the documented times, to the step (a change of the law, the plants or the
    # scenarios that moves them fails here: regenerate with `calibrate.py report --write`)
    assert got["time_s"] == pytest.approx(pin["time_s"], abs=1e-6), (plant, name)
    assert got["join_s"] == pytest.approx(pin["join_s"], abs=1e-6), (plant, name)


@pytest.mark.parametrize("plant", _plants())
def test_calibrated_times_against_the_note(flown, plant):
    times = {s: flown(plant, f"table2_{s}")["time_s"] for s in calibrate.STARTS}
    assert times["diamond"] < min(times["square"], times["circle"])    # the note's order
    join = flown(plant, "table2_square")["join_s"]
    objective, worst = calibrate.score(times, join)
    assert worst <= calibrate.ACHIEVED_WORST_ND[plant], (times, join)
    if plant == "jsbsim":       # the note's times are 6-DOF times: the goals, each
        for s, t in times.items():
            assert abs(t / calibrate.NOTE_TIMES_S[s] - 1.0) <= calibrate.TIME_TOLERANCE_ND
        assert abs(join / calibrate.NOTE_CONVERGENCE_S - 1.0) <= 0.10


def test_the_documented_figures_are_the_pinned_ones():
    doc = (Path(__file__).resolve().parents[1] / "docs" / "calibration.md").read_text()
    for plant in PINS:
        for name in ("table2_square", "table2_diamond", "table2_circle"):
            assert f"{PINS[plant][name]['time_s']:.1f}" in doc, (plant, name)
    assert f"{PINS['jsbsim']['table2_square']['join_s']:.1f}" in doc


def test_the_calibrated_files_are_what_the_calibration_writes(tmp_path):
    camp = campaign.load(calibrate.CALIBRATED_CAMPAIGN)
    for path in calibrate.write_scenarios(camp, calibrate.CALIBRATED_CASE, tmp_path):
        assert path.read_text() == (scenario.SCENARIO_DIR / path.name).read_text(), path.name
