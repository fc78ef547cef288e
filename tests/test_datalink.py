"""The datalink / navigation-error model (plant_models.datalink), without FMI."""

from __future__ import annotations

import json
import math
import statistics

import pytest

from plant_models.datalink import AIRSPEED_FLOOR, Datalink, LinkParams

H = 1.0 / 80.0
FT = 0.3048
QUIET = dict(loss=0.0, position_noise=0.0, velocity_noise=0.0, heading_noise=0.0,
             airspeed_noise=0.0)


def truth(t):
    """A tanker flying north at 200 m/s, turning right at 1 deg/s after 5 s."""
    return (200.0 * t, 10.0, 200.0, 0.0, 0.01 * t, 204.0, 0.0175 if t > 5 else 0.0)


def fly(link, seconds, start=0):
    """(t_end, message, time of validity, valid) after every step."""
    out = []
    n0 = start
    for n in range(n0, n0 + int(round(seconds / H))):
        t = n * H
        link.step(t, H, truth(t))
        out.append((t + H, link.message, link.time_of_validity, link.valid))
    return out


def test_same_seed_same_messages_bit_for_bit_and_another_seed_other_noise():
    a = fly(Datalink(LinkParams(seed=7)), 30.0)
    b = fly(Datalink(LinkParams(seed=7)), 30.0)
    c = fly(Datalink(LinkParams(seed=8)), 30.0)
    assert a == b
    assert [m for _, m, _, _ in a] != [m for _, m, _, _ in c]


def test_rate_and_latency_without_noise_or_loss():
    link = Datalink(LinkParams(rate=10.0, latency=0.2, **QUIET))
    rows = fly(link, 10.0)
    assert link.sent == 100 and link.lost == 0            # one message per 0.1 s
    valid = [(t, m, tov) for t, m, tov, ok in rows if ok]
    # the first message (taken at t = 0) arrives at 0.2 s: valid at the step ending 0.2 s
    assert rows[14][3] is False and rows[15][3] is True and math.isclose(valid[0][0], 0.2)
    for t, m, tov in valid:
        assert m == truth(tov)                             # exact state of its time
        assert 0.2 - 1e-9 <= t - tov <= 0.2 + 0.1 + 1e-9   # latency .. latency + period
    tovs = sorted({tov for _, _, tov in valid})
    assert all(math.isclose(b - a, 0.1) for a, b in zip(tovs, tovs[1:]))


def test_zero_latency_delivers_at_the_end_of_the_step_it_was_taken_in():
    link = Datalink(LinkParams(rate=80.0, latency=0.0, **QUIET))
    rows = fly(link, 1.0)
    assert all(ok and math.isclose(t - tov, H) for t, _, tov, ok in rows)


def test_jitter_messages_may_overtake_but_the_output_never_goes_back_in_time():
    link = Datalink(LinkParams(rate=80.0, latency=0.1, jitter=0.5, **QUIET))
    rows = fly(link, 20.0)
    tovs = [tov for _, _, tov, ok in rows if ok]
    assert all(b >= a for a, b in zip(tovs, tovs[1:]))
    ages = [t - tov for t, _, tov, ok in rows if ok]
    assert min(ages) >= 0.1 - 1e-9 and max(ages) <= 0.6 + H + 1e-9
    assert max(ages) > 0.3          # the jitter does delay


def _runs(flags):
    runs, n = [], 0
    for lost in flags:
        if lost:
            n += 1
        elif n:
            runs.append(n)
            n = 0
    return runs


def _loss_flags(params, n_messages):
    link = Datalink(params)
    flags = []
    for n in range(n_messages):
        lost_before = link.lost
        t = n / params.rate
        link.step(t, 1.0 / params.rate, truth(t))
        flags.append(link.lost > lost_before)
    return flags


@pytest.mark.parametrize("outage_mean", [0.0, 2.0])
def test_loss_fraction_and_outage_length(outage_mean):
    p = LinkParams(rate=10.0, loss=0.2, outage_mean=outage_mean, seed=3)
    flags = _loss_flags(p, 50_000)
    assert abs(sum(flags) / len(flags) - 0.2) < 0.02
    mean_run_s = statistics.mean(_runs(flags)) / 10.0
    expected = max(outage_mean, 1.0 / (1.0 - 0.2) / 10.0)
    assert abs(mean_run_s - expected) < 0.1 * expected


def test_no_loss_and_all_lost():
    assert not any(_loss_flags(LinkParams(loss=0.0), 2000))
    link = Datalink(LinkParams(loss=1.0))
    fly(link, 10.0)
    assert link.sent == 0 and not link.valid and link.message is None


def test_noise_sigma_and_bias():
    p = LinkParams(rate=80.0, latency=0.0, loss=0.0, position_noise=1.0,
                   velocity_noise=0.1, heading_noise=0.001, airspeed_noise=0.2,
                   position_bias_north=5.0, heading_bias=0.01, seed=11)
    link = Datalink(p)
    err = {k: [] for k in ("n", "e", "vn", "psi", "v")}
    for n in range(20_000):
        t = n * H
        link.step(t, H, truth(t))
        true = truth(link.time_of_validity)
        m = link.message
        err["n"].append(m[0] - true[0])
        err["e"].append(m[1] - true[1])
        err["vn"].append(m[2] - true[2])
        err["psi"].append(math.remainder(m[4] - true[4], 2 * math.pi))
        err["v"].append(m[5] - true[5])
        assert m[6] == true[6]                        # turn rate passed unchanged
    for key, mean, sigma in (("n", 5.0, 1.0), ("e", 0.0, 1.0), ("vn", 0.0, 0.1),
                             ("psi", 0.01, 0.001), ("v", 0.0, 0.2)):
        assert abs(statistics.mean(err[key]) - mean) < 0.05 * sigma, key
        assert abs(statistics.stdev(err[key]) / sigma - 1.0) < 0.05, key


def test_gauss_markov_noise_is_correlated_with_the_time_constant():
    p = LinkParams(rate=10.0, latency=0.0, loss=0.0, position_noise=1.0,
                   correlation_time=2.0, seed=5)
    link = Datalink(p)
    errs = []
    for n in range(40_000):
        t = n * 0.1
        link.step(t, 0.1, truth(t))
        errs.append(link.message[0] - truth(link.time_of_validity)[0])
    lag1 = statistics.correlation(errs[:-1], errs[1:])
    assert abs(lag1 - math.exp(-0.1 / 2.0)) < 0.01
    assert abs(statistics.stdev(errs) - 1.0) < 0.1


def test_the_airspeed_of_a_noisy_message_stays_positive():
    link = Datalink(LinkParams(latency=0.0, airspeed_noise=100.0, loss=0.0))
    for n in range(800):
        link.step(n * H, H, (0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0))
        if link.valid:
            assert link.message[5] >= AIRSPEED_FLOOR


def test_state_restore_continues_bit_for_bit_also_through_json():
    p = LinkParams(jitter=0.3, loss=0.3, outage_mean=1.0, correlation_time=3.0, seed=9)
    link = Datalink(p)
    fly(link, 7.0)
    saved = json.loads(json.dumps(link.get_state()))
    first = fly(link, 10.0, start=560)
    other = Datalink(p)
    other.set_state(saved)
    assert fly(other, 10.0, start=560) == first
    link.set_state(saved)
    assert fly(link, 10.0, start=560) == first


def test_a_bad_state_is_refused_and_changes_nothing():
    link = Datalink()
    fly(link, 2.0)
    before = link.get_state()
    for bad in ({}, dict(before, rng=[]), dict(before, pending=[[1.0, 0.0, [1.0]]]),
                dict(before, valid="yes"), dict(before, next=-1)):
        with pytest.raises(ValueError, match="not a datalink state"):
            link.set_state(bad)
        assert link.get_state() == before


@pytest.mark.parametrize("field, value", [
    ("rate", 0.0), ("rate", 81.0), ("latency", -0.1), ("latency", 5.5), ("loss", 1.5),
    ("loss", -0.01), ("position_noise", math.nan), ("heading_noise", -1.0),
    ("velocity_noise", math.inf), ("seed", -1), ("seed", 1.5)])
def test_bad_parameters_name_the_field_and_range(field, value):
    with pytest.raises(ValueError, match=f"link parameter {field} = .* out of range"):
        LinkParams(**{field: value})


def test_navigation_defaults_are_every_step_without_latency_loss_or_velocity_noise():
    p = LinkParams.navigation()
    assert (p.rate, p.latency, p.loss, p.velocity_noise, p.heading_noise) == \
        (80.0, 0.0, 0.0, 0.0, 0.0)
    assert math.isclose(p.position_noise, 3.0 * FT)
