"""The link-aware guidance (guidance_fmu.tracking, guidance_fmu.link), without FMI."""

from __future__ import annotations

import json
import math
import random
import statistics

import pytest

from guidance_fmu import AircraftState, RendezvousGuidance
from guidance_fmu.link import MODE_HOLD, LinkGuidance, TrackingParams
from guidance_fmu.tracking import FilterTimes, StateTracker, propagate
from plant_models import PointMassAircraft

H = 1.0 / 80.0


def _state(ac: PointMassAircraft) -> AircraftState:
    o = ac.outputs()
    return AircraftState(o["north"], o["east"], o["v_north"], o["v_east"], o["heading"],
                         o["airspeed"], o["turn_rate"])


def _turning(seconds, wind=(12.0, -7.0), r=math.radians(1.5)):
    """States of a point mass turning at r in a uniform wind, every step."""
    ac = PointMassAircraft(north=100.0, east=-50.0, heading=0.3, airspeed=204.0)
    ac.step(r, 0.0, *wind, H)
    out = [_state(ac)]
    for _ in range(int(round(seconds / H))):
        ac.step(r, 0.0, *wind, H)
        out.append(_state(ac))
    return out


def test_propagate_flies_the_point_mass_constant_turn_in_wind():
    states = _turning(20.0)
    for k in (1, 80, 800, 1600):
        p = propagate(states[0], k * H)
        q = states[k]
        assert math.hypot(p.north - q.north, p.east - q.east) < 1e-6
        assert math.hypot(p.v_north - q.v_north, p.v_east - q.v_east) < 1e-9
        assert abs(math.remainder(p.heading - q.heading, 2 * math.pi)) < 1e-12
    assert propagate(states[0], 0.0) is states[0]


def test_a_late_noise_free_message_is_brought_forward_exactly():
    states = _turning(30.0)
    track = StateTracker(FilterTimes(10.0, 2.0, 5.0, 2.0))
    lag = 16                                       # 0.2 s of latency
    for k in range(lag, len(states)):
        tov_k = ((k - lag) // 8) * 8               # 10 Hz messages
        est = track.update(states[tov_k], tov_k * H, k * H)
        truth = states[k]
        assert math.hypot(est.north - truth.north, est.east - truth.east) < 1e-5, k
        assert abs(math.remainder(est.heading - truth.heading, 2 * math.pi)) < 1e-9


def test_the_filter_reduces_position_noise_as_documented():
    states = _turning(200.0, r=0.0)
    rng = random.Random(1)
    track = StateTracker(FilterTimes(position=10.0))
    errors = []
    for k in range(0, len(states), 8):
        s = states[k]
        noisy = AircraftState(s.north + rng.gauss(0, 1.0), s.east, s.v_north, s.v_east,
                              s.heading, s.airspeed, s.turn_rate)
        est = track.update(noisy, k * H, k * H)
        if k * H > 60.0:
            errors.append(est.north - s.north)
    a = -math.expm1(-0.1 / 10.0)
    expected = math.sqrt(a / (2 - a))
    assert abs(statistics.pstdev(errors) / expected - 1.0) < 0.3
    assert statistics.pstdev(errors) < 0.1


def test_the_wind_rate_estimate_removes_the_lag_of_a_late_message_in_a_changing_wind():
    """A straight flight in a wind that grows 0.3 m/s per second, 10 Hz messages 0.3 s
    late: held constant, the wind leaves the estimate 0.09 m/s slow; estimated, not."""
    ac = PointMassAircraft(north=0.0, east=0.0, heading=0.0, airspeed=204.0)
    states = []
    for k in range(4000):
        ac.step(0.0, 0.0, 0.3 * k * H, 0.0, H)
        states.append(_state(ac))
    errors = {}
    for tau in (0.0, 0.5):
        track = StateTracker(FilterTimes(position=20.0, wind_rate=tau))
        for k in range(24, len(states)):
            tov_k = ((k - 24) // 8) * 8
            est = track.update(states[tov_k], tov_k * H, k * H)
        errors[tau] = abs(est.v_north - states[-1].v_north)
    assert errors[0.0] > 0.08 and errors[0.5] < 0.005


REC = AircraftState(4000.0, -9000.0, 0.0, 220.0, math.pi / 2, 220.0)
TNK = AircraftState(0.0, 0.0, 204.0, 0.0, 0.0, 204.0, 0.01)


def test_a_perfect_link_is_the_law_bit_for_bit():
    law, link = RendezvousGuidance(), LinkGuidance()
    for k in range(200):
        tnk = propagate(TNK, k * H)
        rec = AircraftState(REC.north, REC.east + 220.0 * k * H, *list(
            REC.__dict__.values())[2:])
        assert link.update(rec, tnk, H, k * H) == law.update(rec, tnk, H)
    assert link.get_state()["gain"] == law.get_state()["gain"]


def test_hold_course_before_the_first_message_and_after_the_coast_limit():
    link = LinkGuidance(tracking=TrackingParams(coast_limit=5.0))
    out = link.update(REC, TNK, H, 0.0, tanker_validity=0.0, tanker_valid=False)
    assert (out.mode, out.heading_rate_cmd, out.acceleration_cmd) == (MODE_HOLD, 0.0, 0.0)
    out = link.update(REC, TNK, H, 0.2, tanker_validity=0.0, tanker_valid=True)
    assert out.mode != MODE_HOLD and out.heading_rate_cmd != 0.0
    # the last message is 4.9 s old: dead reckoning; 5.1 s: hold
    assert link.update(REC, TNK, H, 4.9, tanker_validity=0.0).mode != MODE_HOLD
    assert link.update(REC, TNK, H, 5.1, tanker_validity=0.0).mode == MODE_HOLD
    # a new message: the law again
    back = link.update(REC, propagate(TNK, 5.0), H, 5.2, tanker_validity=5.0)
    assert back.mode != MODE_HOLD


def test_a_receiver_without_navigation_state_holds_course():
    out = LinkGuidance().update(REC, TNK, H, 0.0, receiver_validity=0.0,
                                receiver_valid=False)
    assert out.mode == MODE_HOLD


def test_state_round_trip_through_json_continues_identically():
    link = LinkGuidance()
    for k in range(100):
        link.update(REC, propagate(TNK, (k // 8) * 8 * H), H, k * H + 0.2,
                    tanker_validity=(k // 8) * 8 * H)
    saved = json.loads(json.dumps(link.get_state()))
    other = LinkGuidance()
    other.set_state(saved)
    for k in range(100, 200):
        args = (REC, propagate(TNK, (k // 8) * 8 * H), H, k * H + 0.2)
        assert link.update(*args, tanker_validity=(k // 8) * 8 * H) == \
            other.update(*args, tanker_validity=(k // 8) * 8 * H)


def test_a_snapshot_restores_the_whole_state_and_the_run_continues_identically():
    """snapshot()/restore() (the FMU's per-step undo) hold what get_state holds: the
    law's gain and engagement, the turn-back's phase, both trackers."""
    def tanker(k):
        return propagate(TNK, (k // 8) * 8 * H)

    link = LinkGuidance()
    for k in range(60):
        link.update(REC, tanker(k), H, k * H + 0.2, tanker_validity=(k // 8) * 8 * H)
    state = link.get_state()
    link.set_state(dict(state, turnback_phase=1, turnback_sense=-1,
                        turnback_first_turned=True))
    before = json.dumps(link.get_state())
    snap = link.snapshot()
    twin = LinkGuidance()
    twin.set_state(json.loads(before))
    for k in range(60, 90):         # the state moves on...
        link.update(REC, tanker(k), H, k * H + 0.2, tanker_validity=(k // 8) * 8 * H)
    assert json.dumps(link.get_state()) != before
    link.restore(snap)              # ...and comes back exactly
    assert json.dumps(link.get_state()) == before
    for k in range(60, 120):
        args = (REC, tanker(k), H, k * H + 0.2)
        assert link.update(*args, tanker_validity=(k // 8) * 8 * H) == \
            twin.update(*args, tanker_validity=(k // 8) * 8 * H)


@pytest.mark.parametrize("bad", [
    {"estimate": [1.0], "time": 0.0, "last_validity": 0.0},
    {"estimate": None, "time": math.nan, "last_validity": 0.0},
    {"estimate": None, "time": 0.0}])
def test_a_bad_tracker_state_is_refused_and_changes_nothing(bad):
    link = LinkGuidance()
    link.update(REC, TNK, H, 0.5, tanker_validity=0.3)
    before = link.get_state()
    with pytest.raises(ValueError, match="not a state tracker state"):
        link.set_state(dict(before, tanker_track=bad))
    assert link.get_state() == before


@pytest.mark.parametrize("name", ["tanker_position_tau", "coast_limit"])
def test_bad_tracking_parameters_name_the_parameter(name):
    with pytest.raises(ValueError, match=f"guidance parameter {name} = -1.0"):
        TrackingParams(**{name: -1.0})
