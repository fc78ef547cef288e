"""The turn-back addition (guidance_fmu/turnback.py): its predictions, its parameters
and state, and what it does to whole runs (in-process reference engine)."""

import math
import tomllib

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cosim import scenario
from cosim.reference import simulate_in_process
from cosim.units import FPS, FT
from guidance_fmu import AircraftState, MODE_TURN_BACK, GuidanceParams, RendezvousGuidance
from guidance_fmu import turnback

NMI_FT = 6076.12


# --- predictions ------------------------------------------------------------------------
def test_closing_time_is_distance_over_closure_without_the_stopping_bound():
    assert turnback.closing_time(7000.0, 70.0, 0.0) == pytest.approx(100.0)
    assert turnback.closing_time(0.0, 70.0, 0.1) == 0.0
    assert turnback.closing_time(10.0, 0.0, 0.1) == math.inf


def test_closing_time_is_continuous_where_the_stopping_bound_takes_over():
    k, c = 0.2, 20.0
    r_star = c * c / k
    below = turnback.closing_time(r_star * (1 - 1e-9), c, k)
    above = turnback.closing_time(r_star * (1 + 1e-9), c, k)
    assert below == pytest.approx(above, rel=1e-6)
    # inside r_star: dR/dt = -sqrt(k R), so t = 2 sqrt(R / k)
    assert turnback.closing_time(r_star / 4, c, k) == pytest.approx(2 * math.sqrt(r_star / 4 / k))


def test_wait_and_turn_back_predictions_follow_the_model():
    v_t, v_min, v_max, omega = 204.0, 183.0, 244.0, math.radians(2.0)
    loop = 2 * math.pi / omega
    far = 40000.0 + v_t * loop                 # the reciprocal leg flies 40 km of closure
    wait, turn = turnback.predicted_times(far, v_t, omega, v_min, v_max, 0.0, 0.0)
    assert wait == pytest.approx(far / (v_t - v_min))
    assert turn == pytest.approx(loop + 40000.0 / (v_t + v_t))
    # closer than a loop's worth: the loop overshoots and the receiver chases
    near = 0.5 * v_t * loop
    _, turn = turnback.predicted_times(near, v_t, omega, v_min, v_max, 0.0, 0.0)
    assert turn == pytest.approx(loop + (v_t * loop - near) / (v_max - v_t))
    # a receiver that cannot fly slower than the tanker cannot wait
    wait, _ = turnback.predicted_times(far, v_t, omega, v_t, v_max, 0.0, 0.0)
    assert wait == math.inf


def test_intercept_in_trail_flies_the_tankers_heading():
    # point 10 km ahead (north) of the receiver, moving north at 200 m/s; 250 m/s
    t, psi = turnback.intercept(0.0, 10000.0, 0.0, 200.0, 250.0)
    assert t == pytest.approx(10000.0 / 50.0)
    assert psi == pytest.approx(0.0, abs=1e-12)
    # abeam: the collision course leads the target, |r + v t| = V t
    t, psi = turnback.intercept(10000.0, 0.0, 0.0, 200.0, 250.0)
    assert math.hypot(10000.0, 200.0 * t) == pytest.approx(250.0 * t)
    assert 0.0 < psi < 0.5 * math.pi
    assert turnback.intercept(0.0, 10000.0, 0.0, 200.0, 200.0)[0] == math.inf


# --- parameters and state ----------------------------------------------------------------
def test_the_switch_is_0_or_1():
    assert GuidanceParams(turnback=0.0).turnback == 0.0
    with pytest.raises(ValueError, match=r"turnback = 0.5 must be 0 \(off\) or 1 \(on\)"):
        GuidanceParams(turnback=0.5)
    with pytest.raises(ValueError, match="turnback_margin = -1.0 s is out of range"):
        GuidanceParams(turnback_margin=-1.0)


def _fig2(**guidance):
    data = tomllib.loads(scenario.resolve("fig2").read_text())
    data["guidance"] = guidance
    return data


def test_scenario_keys_in_the_notes_units():
    case = scenario.parse(_fig2(turnback=False, turnback_margin_s=30.0, turnback_gap_ft=2000.0,
                                turnback_intercept_time_s=900.0)).case
    g = case.guidance
    assert (g.turnback, g.turnback_margin, g.turnback_intercept_time) == (0.0, 30.0, 900.0)
    assert g.turnback_gap == pytest.approx(2000.0 * FT)
    assert scenario.parse(_fig2()).case.guidance.turnback == 1.0     # the default: on
    g = scenario.parse(_fig2(turnback_brake_fraction=0.3, turnback_handback_range_ft=2000.0,
                             turnback_turn_margin_s=0.0,
                             turnback_far_range_ft=60000.0)).case.guidance
    assert (g.turnback_brake_fraction, g.turnback_turn_margin) == (0.3, 0.0)
    assert g.turnback_handback_range == pytest.approx(2000.0 * FT)
    assert g.turnback_far_range == pytest.approx(60000.0 * FT)


@pytest.mark.parametrize("key, value, message", [
    ("turnback", 1, r"'guidance.turnback' = 1 must be true or false"),
    ("turnback_margin_s", -5.0, r"'guidance.turnback_margin_s' = -5.0 is out of range"),
    ("turnback_gap_ft", "far", r"'guidance.turnback_gap_ft' = 'far' must be a number"),
    ("turnback_gap", 10.0, r"unknown key 'guidance.turnback_gap'; did you mean "
                           r"'turnback_gap_ft'"),
])
def test_bad_scenario_keys_name_the_key(key, value, message):
    with pytest.raises(scenario.ScenarioError, match=message):
        scenario.parse(_fig2(**{key: value}))


def test_state_round_trips_and_bad_states_are_rejected():
    law = RendezvousGuidance()
    law.turn_back.phase, law.turn_back.sense = turnback.OUTBOUND, -1
    saved = law.get_state()
    other = RendezvousGuidance()
    other.set_state(saved)
    assert other.get_state() == saved
    other.set_state({"engaged": True, "gain": 3.0})          # saved before the addition
    assert other.turn_back.phase == turnback.IDLE
    assert other.turn_back.first_turned is False
    with pytest.raises(ValueError, match="turnback_first_turned = 1 is not a boolean"):
        other.set_state(dict(saved, turnback_first_turned=1))
    for phase, sense in ((len(turnback.PHASE_NAMES), 1), (turnback.OUTBOUND, 0),
                         (turnback.IDLE, 1), (True, 1)):
        with pytest.raises(ValueError, match="is not a turn-back state"):
            other.set_state(dict(saved, turnback_phase=phase, turnback_sense=sense))


# --- whole runs ------------------------------------------------------------------------
STEP_S = 0.05        # 20 Hz: a quarter of the shipped 80 Hz, to keep the runs cheap


def _case(north_ft, east_ft, heading_deg, airspeed_fps, turn_dps=0.0, stop_s=1500.0,
          **guidance):
    data = {
        "name": "turn-back test",
        "simulation": {"step_s": STEP_S, "stop_time_s": stop_s},
        "receiver": {"north_ft": north_ft, "east_ft": east_ft, "heading_deg": heading_deg,
                     "airspeed_fps": airspeed_fps},
        "tanker": {"north_ft": 0.0, "east_ft": 0.0, "heading_deg": 0.0, "airspeed_fps": 670.0},
        "guidance": guidance,
    }
    if turn_dps:
        data["tanker"]["maneuver"] = [{"start_s": 30.0, "duration_s": 90.0,
                                       "turn_rate_dps": turn_dps}]
    return scenario.parse(data).case


def _starts(modes):
    """How often the addition took over (mode entering MODE_TURN_BACK; at the first row
    too: the guidance's outputs at t = 0 are already the law's)."""
    modes = list(modes)
    return sum(1 for a, b in zip([None] + modes, modes) if b == MODE_TURN_BACK != a)


def test_a_receiver_waiting_ahead_turns_back_and_meets_much_sooner():
    # 15 nmi ahead on the tanker's track at 600 ft/s: waiting closes at 70 ft/s
    kw = dict(north_ft=15 * NMI_FT, east_ft=0.0, heading_deg=0.0, airspeed_fps=600.0,
              stop_s=2500.0)
    off = simulate_in_process(_case(**kw, turnback=False), record_every=20)
    on = simulate_in_process(_case(**kw), record_every=1)
    assert off.rendezvous and on.rendezvous
    assert on.time < off.time - 500.0, (on.time, off.time)
    modes = on.columns["guidance.mode"]
    assert _starts(modes) == 1
    assert MODE_TURN_BACK not in off.columns["guidance.mode"]
    f = on.final
    assert f["distance"] / FT < 19.0 and math.degrees(f["heading_error"]) < 0.01
    assert f["airspeed_error"] / FPS < 0.7


ALLOWANCE_S = 600.0   # extra stop time the run with the addition gets


@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["ahead", "behind", "any"]),
       along_nmi=st.floats(3.0, 12.0), lateral_nmi=st.floats(-4.0, 4.0),
       heading_deg=st.floats(-180.0, 180.0), airspeed_fps=st.floats(600.0, 800.0),
       turn_dps=st.sampled_from([0.0, 1.0, -1.0]))
def test_the_addition_never_makes_a_case_that_met_fail_to_meet(
        kind, along_nmi, lateral_nmi, heading_deg, airspeed_fps, turn_dps):
    """Bounded form of "a case that met the tanker before still meets it".

    A run can only be checked to a finite stop time, and the addition may make a case
    slower (its prediction is a model), so the property tested is: for a random start,
    if the law alone meets the tanker within 1,500 s, the law with the addition meets
    it within 1,500 + 600 s, inside the note's end state, and takes over at most twice
    (no dithering).  Starts: "ahead" on the tanker's track, nearly on its heading (the
    turn-back), "behind" it (the intercept, engaged here from 300 s to go instead of the
    default 1,200 s so that it happens within the short runs), or anywhere; with a
    straight tanker or its 90 deg turn from 30 s (which aborts a maneuver under way).
    20 Hz instead of 80 Hz, and 8 examples, to keep the suite fast: a cheap check of
    the property, not a proof; the envelope campaign measures it on 500 starts.
    """
    if kind == "ahead":
        north, east = along_nmi * NMI_FT, lateral_nmi * 0.25 * NMI_FT
        heading_deg = heading_deg / 9.0                       # within 20 deg
    elif kind == "behind":
        north, east = -along_nmi * NMI_FT, lateral_nmi * NMI_FT
    else:
        b = math.radians(heading_deg * 2.0 + 17.0)
        north, east = along_nmi * NMI_FT * math.cos(b), along_nmi * NMI_FT * math.sin(b)
    kw = dict(north_ft=north, east_ft=east, heading_deg=heading_deg,
              airspeed_fps=airspeed_fps, turn_dps=turn_dps, turnback_intercept_time_s=300.0)
    off = simulate_in_process(_case(**kw, turnback=False), record_every=1 << 30)
    if not off.rendezvous:
        event("the law alone did not meet within 1,500 s")
        return                              # nothing to keep: the property holds
    on = simulate_in_process(_case(**kw, stop_s=1500.0 + ALLOWANCE_S), record_every=1)
    assert on.rendezvous, (kind, north, east, heading_deg, off.time, on.final)
    f = on.final
    assert f["distance"] / FT < 19.0 and math.degrees(f["heading_error"]) < 0.01
    assert f["airspeed_error"] / FPS < 0.7
    starts = _starts(on.columns["guidance.mode"])
    event(f"{kind}: the addition took over {starts} time(s)")   # --hypothesis-show-statistics
    assert starts <= 2


FAR_STOP_S = 3000.0


@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(range_nmi=st.floats(20.0, 40.0), bearing_deg=st.floats(0.0, 360.0),
       heading_deg=st.floats(-180.0, 180.0), airspeed_fps=st.floats(600.0, 800.0),
       turn_dps=st.sampled_from([0.0, 1.0, -1.0]))
def test_the_addition_never_makes_a_far_start_that_met_fail_to_meet(
        range_nmi, bearing_deg, heading_deg, airspeed_fps, turn_dps):
    """The property above for starts 20-40 nmi out at any bearing and heading (the
    envelope's far half, beyond ``turnback_far_range``), with the defaults: where the
    first-turn choice, the intercept and the approach in trail act.  If the law alone
    meets within 3,000 s, the law with the addition meets within 3,000 + 600 s, inside
    the note's end state, and takes over at most 3 times (first turn, intercept and
    approach may follow one another)."""
    b = math.radians(bearing_deg)
    kw = dict(north_ft=range_nmi * NMI_FT * math.cos(b),
              east_ft=range_nmi * NMI_FT * math.sin(b), heading_deg=heading_deg,
              airspeed_fps=airspeed_fps, turn_dps=turn_dps, stop_s=FAR_STOP_S)
    off = simulate_in_process(_case(**kw, turnback=False), record_every=1 << 30)
    if not off.rendezvous:
        event("the law alone did not meet within 3,000 s")
        return
    kw["stop_s"] = FAR_STOP_S + ALLOWANCE_S
    on = simulate_in_process(_case(**kw), record_every=20)
    assert on.rendezvous, (kw, off.time, on.final)
    f = on.final
    assert f["distance"] / FT < 19.0 and math.degrees(f["heading_error"]) < 0.01
    assert f["airspeed_error"] / FPS < 0.7
    starts = _starts(on.columns["guidance.mode"])
    event(f"the addition took over {starts} time(s), {on.time - off.time:+.0f} s")
    assert starts <= 3


# --- first turn, approach -------------------------------------------------------------
def test_turn_then_intercept_is_the_intercept_when_already_on_its_course():
    rel_e, rel_n, v_t, v = 30000.0, -5000.0, 204.0, 244.0
    t_int, psi = turnback.intercept(rel_e, rel_n, 0.0, v_t, v)
    omega = math.radians(2.0)
    for sense in (1, -1):
        total = turnback.turn_then_intercept(rel_e, rel_n, psi, v, 0.0, v_t, sense, omega, v)
        assert total == pytest.approx(t_int, rel=1e-9)


def test_turn_then_intercept_is_mirror_symmetric():
    omega, v_t, v = math.radians(2.0), 204.0, 244.0
    right = turnback.turn_then_intercept(40000.0, -8000.0, math.radians(200.0), 210.0, 0.0,
                                         v_t, 1, omega, v)
    left = turnback.turn_then_intercept(-40000.0, -8000.0, math.radians(160.0), 210.0, 0.0,
                                        v_t, -1, omega, v)
    assert right == pytest.approx(left, rel=1e-9)
    # turning 170 deg the short way and 190 deg the long way: the short way is quicker
    short = turnback.turn_then_intercept(0.0, 60000.0, math.radians(170.0), 210.0, 0.0,
                                         v_t, -1, omega, v)
    long_ = turnback.turn_then_intercept(0.0, 60000.0, math.radians(170.0), 210.0, 0.0,
                                         v_t, 1, omega, v)
    assert short < long_


def _state(north_ft, east_ft, heading_deg, airspeed_fps, turn_rate=0.0):
    psi = math.radians(heading_deg)
    v = airspeed_fps * FPS
    return AircraftState(north_ft * FT, east_ft * FT, v * math.cos(psi), v * math.sin(psi),
                         psi, v, turn_rate)


# envelope case 324 at its start: 36 nmi west of the tanker, heading 198 deg, away
_FAR_WEST = dict(north_ft=5483.0, east_ft=-36.0 * NMI_FT, heading_deg=197.6,
                 airspeed_fps=669.0)


def test_the_laws_reorientation_turn_is_flown_the_quicker_way_round():
    p = GuidanceParams()
    tanker = _state(0.0, 0.0, 0.0, 670.0)
    receiver = _state(**_FAR_WEST)
    omega = p.turn_rate_max
    tb = turnback.TurnBack()
    # the law turns right (the long way onto the intercept course): the addition turns left
    cmd, accel = tb.step(p, receiver, tanker, 0.0, 0.0, omega, 0.1, reorienting=True)
    assert (tb.phase, tb.sense, cmd, accel) == (turnback.FIRST_TURN, -1, -omega, 0.1)
    # the law already turns left: nothing to change
    tb = turnback.TurnBack()
    assert tb.step(p, receiver, tanker, 0.0, 0.0, -omega, 0.1, reorienting=True) == (-omega, 0.1)
    assert tb.phase == turnback.IDLE
    # not while PN flies, not inside turnback_far_range, not with the margin at 0 (off)
    for params, reorienting in ((p, False), (GuidanceParams(turnback_far_range=80000.0), True),
                                (GuidanceParams(turnback_turn_margin=0.0), True)):
        tb = turnback.TurnBack()
        assert tb.step(params, receiver, tanker, 0.0, 0.0, omega, 0.1,
                       reorienting=reorienting) == (omega, 0.1)
        assert tb.phase == turnback.IDLE
    # the turn goes on, in its sense, until the heading is on the intercept course
    tb = turnback.TurnBack()
    tb.step(p, receiver, tanker, 0.0, 0.0, omega, 0.1, reorienting=True)
    _, psi = turnback.intercept(-receiver.east - p.turnback_gap, -receiver.north, 0.0,
                                tanker.airspeed, p.airspeed_max)
    on_course = _state(5483.0, -36.0 * NMI_FT, math.degrees(psi), 669.0)
    assert tb.step(p, on_course, tanker, 0.0, 0.0, omega, 0.1) == (omega, 0.1)
    assert tb.phase == turnback.IDLE


def test_the_approach_brakes_late_and_hands_back_at_the_handback_range():
    p = GuidanceParams()
    tanker = _state(0.0, 0.0, 0.0, 670.0)
    tb = turnback.TurnBack()
    tb.phase, tb.sense = turnback.APPROACH, 1
    # far behind: the upper airspeed limit
    _, accel = tb.step(p, _state(-60000.0, 0.0, 0.0, 790.0), tanker, 0.0, 0.0, 0.01, -0.2)
    assert accel == pytest.approx(10.0 * FPS / p.speed_time_constant)
    # on the profile: the profile's own deceleration, rho_b a_max
    r_h, rho, rho_b, a = (p.turnback_handback_range, p.stopping_fraction,
                          p.turnback_brake_fraction, p.accel_max)
    rng = 2000.0
    excess = math.sqrt(2.0 * a * (rho * r_h + rho_b * (rng - r_h)))
    cmd, accel = tb.step(p, _state(-rng / FT, 0.0, 0.0, (tanker.airspeed + excess) / FPS),
                         tanker, 0.0, 0.0, 0.01, -0.2)
    assert cmd == 0.01                                  # the law steers
    assert accel == pytest.approx(-rho_b * a)
    assert tb.phase == turnback.APPROACH
    # at the handback range the profile meets the law's bound sqrt(2 rho a R), continuous
    at_h = math.sqrt(2.0 * a * (rho * r_h + rho_b * 0.0))
    assert at_h == pytest.approx(math.sqrt(2.0 * rho * a * r_h))
    assert tb.step(p, _state(-0.9 * r_h / FT, 0.0, 0.0, 700.0), tanker, 0.0, 0.0, 0.01,
                   -0.2) == (0.01, -0.2)
    assert tb.phase == turnback.IDLE
    # a braking fraction not above the law's stopping fraction: no approach
    tb.phase, tb.sense = turnback.APPROACH, 1
    weak = GuidanceParams(turnback_brake_fraction=0.1)
    assert tb.step(weak, _state(-60000.0, 0.0, 0.0, 750.0), tanker, 0.0, 0.0, 0.01,
                   -0.2) == (0.01, -0.2)
    assert tb.phase == turnback.IDLE


def test_a_far_chase_turned_the_quicker_way_meets_much_sooner():
    # envelope case 324's start, calm, the tanker's 90 deg right turn from 30 s
    kw = dict(**_FAR_WEST, turn_dps=1.0, stop_s=3500.0)
    off = simulate_in_process(_case(**kw, turnback=False), record_every=1 << 30)
    on = simulate_in_process(_case(**kw), record_every=20)
    assert off.rendezvous and on.rendezvous
    assert on.time < off.time - 500.0, (on.time, off.time)
    f = on.final
    assert f["distance"] / FT < 19.0 and math.degrees(f["heading_error"]) < 0.01
    assert f["airspeed_error"] / FPS < 0.7
