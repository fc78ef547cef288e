"""The in-process reference simulation on the note's starts (point mass, 80 Hz)."""

import dataclasses
import math

import pytest

from cosim import scenario
from cosim.case import RendezvousMonitor
from cosim.reference import simulate_in_process
from cosim.units import FPS, FT

PAPER = ["fig2", "table2_square", "table2_diamond", "table2_circle"]


def _with_lags(case, tau):
    rec = dict(case.receiver, turn_rate_tau=tau, accel_tau=tau)
    tnk = dict(case.tanker, turn_rate_tau=tau, accel_tau=tau)
    return dataclasses.replace(case, receiver=rec, tanker=tnk)


@pytest.mark.parametrize("lag_s", [0.0, 1.0], ids=["perfect", "lag1s"])
@pytest.mark.parametrize("name", PAPER)
def test_paper_starts_in_wind_reach_the_published_end_state(name, lag_s):
    sc = scenario.load(name)
    assert len(sc.case.wind.east_breakpoints) > 1
    result = simulate_in_process(_with_lags(sc.case, lag_s), record_every=800)
    assert result.rendezvous, f"{name}: no rendezvous by {result.sim_time} s"
    f = result.final
    assert f["distance"] / FT < 19.0
    assert math.degrees(f["heading_error"]) < 0.01
    assert f["airspeed_error"] / FPS < 0.7
    # the tanker really turned (90 deg right between 30 s and 120 s)
    heading = result.columns["tanker.heading"]
    assert heading[0] == 0.0 and heading[-1] == pytest.approx(math.pi / 2, abs=0.02)


def test_wind_is_on_and_varies_with_east_position():
    wind = scenario.load("fig2").case.wind
    assert wind.at(0.0, 0.0)[0] == pytest.approx(40 * FPS)
    assert wind.at(0.0, -50000 * FT)[0] == pytest.approx(-40 * FPS)


def test_jacobi_run_is_deterministic():
    case = dataclasses.replace(scenario.load("fig2").case, stop_time=60.0)
    a = simulate_in_process(case)
    b = simulate_in_process(case)
    assert a.columns == b.columns
    assert len(a.columns["time"]) == 60 * 80 + 1
    assert a.columns["time"][-1] == 4800 * case.step   # step count x step, no drift


def test_monitor_needs_the_hold_time_and_the_range_gate():
    m = RendezvousMonitor(threshold=0.3, hold_time=20.0, standoff_behind=0.0,
                          range_max=300.0)
    assert not m.update(0.0, 10.0, 0.1)
    assert not m.update(20.0, 10.0, 0.1)         # exactly 20 s: not "more than"
    assert m.update(20.0125, 10.0, 0.1)
    far = RendezvousMonitor(0.3, 20.0, 0.0, 300.0)
    assert not any(far.update(t, 10000.0, 0.0) for t in range(100))
    reset = RendezvousMonitor(0.3, 20.0, 0.0, 300.0)
    reset.update(0.0, 1.0, 0.0)
    reset.update(15.0, 1.0, 1.0)                 # closure too high: hold restarts
    assert not reset.update(30.0, 1.0, 0.0)


@pytest.mark.parametrize("turn_dps, duration_s", [(-2.0, 45.0), (-1.5, 60.0)])
def test_head_on_pass_after_a_left_tanker_turn_still_meets(turn_dps, duration_s):
    """The receiver passes the tanker head-on and must turn back: with the printed
    Eq. (8) sign and PN latched for good this case flew off to 1e6 ft and more."""
    from plant_models import FlightPlan, Segment
    from cosim.units import DEG
    case = scenario.load("table2_square").case
    case = dataclasses.replace(case, stop_time=3000.0, flight_plan=FlightPlan(
        [Segment(30.0, duration_s, turn_dps * DEG)]))
    result = simulate_in_process(case, record_every=80)
    assert result.rendezvous
    assert result.final["distance"] / FT < 19.0
    # one record per second: after the first minute it had to reorient (mode 0) again
    assert 0 in result.columns["guidance.mode"][60:]


@pytest.mark.parametrize("north_ft, east_ft, heading_deg", [
    (20000.0, 0.0, 0.0),        # directly ahead of the tanker, same heading
    (0.0, 15000.0, 0.0),        # beside it, same heading
    (30000.0, 0.0, 180.0),      # ahead, head-on
    (-2000.0, 0.0, 0.0),        # just behind, in trail from the start
])
def test_receiver_ahead_beside_or_behind_the_straight_tanker_meets(north_ft, east_ft,
                                                                   heading_deg):
    case = scenario.load("fig2_calm").case
    case = dataclasses.replace(case, stop_time=3000.0, receiver=dict(
        case.receiver, north=north_ft * FT, east=east_ft * FT,
        heading=math.radians(heading_deg)))
    result = simulate_in_process(case, record_every=800)
    assert result.rendezvous, (north_ft, east_ft, heading_deg, result.final)
    assert result.final["distance"] / FT < 19.0
    assert math.degrees(result.final["heading_error"]) < 0.01
