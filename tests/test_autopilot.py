"""The inner-loop autopilot (plant_models.autopilot) on a simple airframe model.

The toy airframe below is plain Python: a first-order roll-rate response to the
aileron, a first-order pitch-rate response to the elevator, a level-turn heading
rate that is 5 % short of g*tan(bank)/V (so the feed-forward bank alone is not
enough and the integral correction has work to do), a climb rate from the pitch
above the angle of attack the bank needs, and an airspeed driven by throttle
against a speed-stable drag.  The same laws fly the JSBSim airframes in
tests/test_jsbsim_aircraft.py.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import pytest

from plant_models.autopilot import G0, Autopilot, AutopilotGains, Measurements, Trim

V0 = 228.6                       # 750 ft/s
H0 = 7620.0                      # 25,000 ft
DT = 1.0 / 80.0
RATE = math.radians(2.0)


class ToyAirframe:
    """Roll, pitch, heading, altitude and speed of a generic airframe (SI)."""

    K_AIL = 2.0        # rad/s of roll rate per unit aileron
    K_ELE = 1.5        # rad/s of pitch rate per unit (nose-up) elevator
    K_THR = 6.0        # m/s2 per unit throttle
    TRIM = Trim(aileron=0.01, elevator=-0.05, rudder=0.0, throttle=0.4, pitch=0.035,
                alpha=0.035)

    def __init__(self, airspeed=V0, altitude=H0, turn_efficiency=0.95):
        self.v, self.h = airspeed, altitude
        self.phi = self.theta = self.p = self.q = self.psi = self.psidot = self.hdot = 0.0
        self.eff = turn_efficiency

    def measure(self) -> Measurements:
        return Measurements(self.v, self.h, self.hdot, self.phi, self.theta, self.p, self.q,
                            0.0, self.psidot, 0.0)

    def step(self, c, dt):
        t = self.TRIM
        self.p += (self.K_AIL * (c.aileron - t.aileron) - self.p) / 0.4 * dt
        self.q += (-self.K_ELE * (c.elevator - t.elevator) - self.q) / 0.3 * dt
        self.phi += self.p * dt
        self.theta += self.q * dt
        self.psidot = self.eff * G0 * math.tan(self.phi) / self.v
        self.psi += self.psidot * dt
        gamma = self.theta - t.alpha / max(math.cos(self.phi), 0.2)
        self.hdot = self.v * math.sin(gamma)
        self.h += self.hdot * dt
        drag = 0.02 * (self.v - V0) + 0.5 * (1.0 / math.cos(self.phi) - 1.0)
        self.v += (self.K_THR * (c.throttle - t.throttle) - drag - G0 * math.sin(gamma)) * dt


GAINS = AutopilotGains(aileron_per_roll_rate_cmd=1.0 / ToyAirframe.K_AIL,
                       aileron_per_roll_rate=0.2,
                       elevator_per_pitch_rate_cmd=-1.0 / ToyAirframe.K_ELE,
                       elevator_per_pitch_rate=-0.3,
                       throttle_per_accel=1.0 / ToyAirframe.K_THR)


def fly(ap, plane, seconds, rate_cmd=0.0, acceleration_cmd=0.0, every=None):
    """Fly ``seconds``; returns a list of (t, plane snapshot dict, controls)."""
    out = []
    for k in range(round(seconds / DT)):
        r = rate_cmd(k * DT) if callable(rate_cmd) else rate_cmd
        a = acceleration_cmd(k * DT) if callable(acceleration_cmd) else acceleration_cmd
        c = ap.update(plane.measure(), r, a, DT)
        plane.step(c, DT)
        out.append(((k + 1) * DT, dict(vars(plane)), c, ap.bank_cmd))
    return out


def make(**kw):
    plane = ToyAirframe(**{k: v for k, v in kw.items() if k in ("airspeed", "altitude",
                                                                  "turn_efficiency")})
    ap = Autopilot(kw.get("gains", GAINS), ToyAirframe.TRIM, kw.get("hold", H0),
                   plane.v, **{k: v for k, v in kw.items()
                               if k in ("turn_rate_max", "accel_max", "airspeed_min",
                                        "airspeed_max")})
    return ap, plane


def test_coordinated_turn_tracks_the_heading_rate_with_integral_correction():
    ap, plane = make()
    run = fly(ap, plane, 60.0, RATE)
    settled = [s for t, s, _, _ in run if t > 30.0]
    assert max(abs(s["psidot"] - RATE) for s in settled) < math.radians(0.005)
    # the plane turns 5 % short of g tan(phi)/V: the bank is steeper than the
    # feed-forward atan(V r / g) by the integral correction
    bank_ff = math.atan(V0 * RATE / G0)
    bank_needed = math.atan(V0 * RATE / (0.95 * G0))
    assert settled[-1]["phi"] == pytest.approx(bank_needed, abs=math.radians(0.05))
    assert settled[-1]["phi"] > bank_ff + math.radians(1.0)
    assert max(abs(s["h"] - H0) for _, s, _, _ in run) < 5.0
    # back to straight flight
    run = fly(ap, plane, 40.0, 0.0)
    assert abs(run[-1][1]["psidot"]) < math.radians(0.005)
    assert abs(run[-1][1]["phi"]) < math.radians(0.05)


def test_bank_command_is_rate_and_magnitude_limited():
    gains = dataclasses.replace(GAINS, bank_max=math.radians(20.0),
                                bank_rate_max=math.radians(5.0))
    ap, plane = make(gains=gains, turn_rate_max=math.radians(6.0))
    run = fly(ap, plane, 30.0, lambda t: math.radians(6.0) if t < 15.0 else -math.radians(6.0))
    banks = [b for _, _, _, b in run]
    steps = [abs(b1 - b0) for b0, b1 in zip([0.0] + banks, banks)]
    assert max(steps) <= math.radians(5.0) * DT * (1 + 1e-12)
    assert max(abs(b) for b in banks) <= math.radians(20.0) + 1e-12
    assert max(banks) == pytest.approx(math.radians(20.0))
    assert min(banks) == pytest.approx(-math.radians(20.0))
    # the integrator did not wind up while the bank was limited: the roll out of the
    # left turn to level flight ends without a swing through to the right
    run = fly(ap, plane, 40.0, 0.0)
    assert max(b for _, _, _, b in run) < math.radians(1.0)


def test_heading_rate_command_is_clamped_to_its_limit():
    ap, plane = make(turn_rate_max=math.radians(1.0))
    run = fly(ap, plane, 60.0, math.radians(3.0))
    assert run[-1][1]["psidot"] == pytest.approx(math.radians(1.0), abs=math.radians(0.005))


def test_altitude_hold_recovers_an_offset_and_holds_through_a_turn():
    ap, plane = make(hold=H0 + 30.0)
    run = fly(ap, plane, 40.0)
    assert abs(run[-1][1]["h"] - (H0 + 30.0)) < 0.5
    climb = max(s["hdot"] for _, s, _, _ in run)
    assert climb <= ap.gains.climb_rate_max * 1.2
    run = fly(ap, plane, 60.0, RATE)
    assert max(abs(s["h"] - (H0 + 30.0)) for t, s, _, _ in run if t > 30.0) < 0.5


def test_acceleration_command_moves_the_airspeed_reference_within_the_envelope():
    ap, plane = make(airspeed_min=200.0, airspeed_max=240.0, accel_max=0.6096)
    run = fly(ap, plane, 60.0, acceleration_cmd=5.0)             # clamped to 0.6096 m/s2
    # the reference integrates the clamped command and stops at the upper limit
    assert ap.airspeed_ref == 240.0
    assert abs(run[-1][1]["v"] - 240.0) < 0.3
    run = fly(ap, plane, 10.0, acceleration_cmd=-0.3)
    assert ap.airspeed_ref == pytest.approx(240.0 - 3.0, abs=1e-9)
    run = fly(ap, plane, 200.0, acceleration_cmd=-0.6096)
    assert ap.airspeed_ref == 200.0
    assert abs(run[-1][1]["v"] - 200.0) < 0.3
    for _, _, c, _ in run:
        assert ap.gains.throttle_min <= c.throttle <= ap.gains.throttle_max


def test_speed_tracking_follows_an_acceleration_ramp():
    ap, plane = make()
    ref = V0
    worst = 0.0
    for k in range(round(40.0 / DT)):
        a = 0.6096 if k * DT < 20.0 else -0.6096
        ref += a * DT
        c = ap.update(plane.measure(), 0.0, a, DT)
        plane.step(c, DT)
        worst = max(worst, abs(plane.v - ref))
    assert worst < 0.3                                   # m/s (~1 ft/s)


def test_throttle_saturation_does_not_wind_up_the_speed_integral():
    gains = dataclasses.replace(GAINS, throttle_max=0.45)
    ap, plane = make(gains=gains)
    fly(ap, plane, 30.0, acceleration_cmd=0.6096)               # wants far more than 0.45
    assert ap.get_state()["speed_integral"] == 0.0
    run = fly(ap, plane, 5.0)
    assert run[-1][2].throttle == 0.45                   # still short of the reference


def test_state_round_trip_and_reset():
    ap, plane = make()
    fly(ap, plane, 10.0, RATE, 0.3)
    state = ap.get_state()
    m = plane.measure()
    c1 = ap.update(m, RATE, 0.3, DT)
    ap.set_state(state)
    c2 = ap.update(m, RATE, 0.3, DT)
    assert c1 == c2
    ap.reset()
    fresh, _ = make()
    assert ap.get_state() == fresh.get_state()


@pytest.mark.parametrize("field, value, match", [
    ("bank_max", 0.0, "bank_max = 0.0 is out of range"),
    ("bank_max", math.radians(85.0), "bank_max"),
    ("roll_time_constant", -1.0, "roll_time_constant = -1.0 is out of range"),
    ("turn_ki", -0.1, "turn_ki = -0.1 is out of range"),
    ("speed_ki", math.nan, "speed_ki = nan is not finite"),
    ("throttle_max", 1.5, "throttle limits"),
])
def test_invalid_gains_are_errors_naming_the_gain(field, value, match):
    with pytest.raises(ValueError, match=match):
        Autopilot(dataclasses.replace(GAINS, **{field: value}), ToyAirframe.TRIM, H0, V0)


def test_invalid_limits_are_errors():
    with pytest.raises(ValueError, match="airspeed_max"):
        Autopilot(GAINS, ToyAirframe.TRIM, H0, V0, airspeed_min=240.0, airspeed_max=200.0)
    with pytest.raises(ValueError, match="turn_rate_max"):
        Autopilot(GAINS, ToyAirframe.TRIM, H0, V0, turn_rate_max=0.0)


def test_import_plant_models_needs_no_third_party_package():
    code = ("import sys; before = set(sys.modules); import plant_models; "
            "new = sorted(m.split('.')[0] for m in set(sys.modules) - before); "
            "print(sorted(set(m for m in new if m not in sys.stdlib_module_names)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "['plant_models']"
