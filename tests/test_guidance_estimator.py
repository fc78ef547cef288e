"""Rendezvous-point estimator, Eqs. (9)-(11), (3), (5)."""

import math

import pytest
from hypothesis import given, strategies as st

from guidance_fmu import estimator, geometry

V = 200.0


def _estimate(rec_e, rec_n, rec_psi, tgt_psi=0.0, turn=0.0):
    return estimator.estimate_rendezvous(rec_e, rec_n, rec_psi, 220.0, 0.0, 0.0, tgt_psi,
                                         tgt_psi, V, turn)


@given(heading=st.floats(-math.pi, math.pi), distance=st.floats(1.0, 1e6))
def test_directly_behind_gives_zero_time(heading, distance):
    ue, un = geometry.heading_unit(heading)
    est = estimator.estimate_rendezvous(-distance * ue, -distance * un, heading, 220.0,
                                        0.0, 0.0, heading, heading, V, 0.0)
    assert est.t_hat == pytest.approx(0.0, abs=1e-9 * distance)
    assert est.along_track == pytest.approx(distance)
    assert est.east == pytest.approx(0.0, abs=1e-6 * distance)


@given(heading=st.floats(-math.pi, math.pi), distance=st.floats(1.0, 1e6))
def test_directly_ahead_gives_positive_time(heading, distance):
    ue, un = geometry.heading_unit(heading)
    est = estimator.estimate_rendezvous(distance * ue, distance * un, heading, 220.0,
                                        0.0, 0.0, heading, heading, V, 0.0)
    assert est.t_hat == pytest.approx(2.0 * distance / 220.0)
    assert est.along_track == pytest.approx(-distance)


def test_cubic_factor_is_symmetric_and_bounded():
    for d in (0.0, 0.3, 1.0, math.pi / 2, 2.5, math.pi):
        assert estimator.cubic_factor(d) == estimator.cubic_factor(-d)
        assert -1.0 <= estimator.cubic_factor(d) <= 1.0
    assert estimator.cubic_factor(0.0) == 1.0
    assert estimator.cubic_factor(math.pi) == -1.0


def test_time_is_never_negative():
    # receiver beside the tanker, heading 90 deg off: printed signed cubic went negative
    for psi in (-math.pi / 2, math.pi / 2, -2.0, 2.0):
        est = _estimate(-1000.0, 5000.0, psi)
        assert est.t_hat >= 0.0


def test_straight_propagation_and_final_constraints():
    est = _estimate(-30000.0, 0.0, math.pi / 2)   # beside, flying east across the track
    assert est.east == pytest.approx(0.0, abs=1e-9)
    assert est.north == pytest.approx(V * est.t_hat)
    assert est.heading == 0.0
    assert est.los == pytest.approx(-math.pi / 2)   # Eq. (5): arriving from the south


def test_turning_propagation_stays_on_the_circle():
    r = math.radians(1.5)
    est = _estimate(-30000.0, 0.0, math.pi / 2, turn=r)
    radius = V / r
    # tanker turning right from north about the centre (radius, 0)
    assert math.hypot(est.east - radius, est.north) == pytest.approx(radius, rel=1e-9)
    assert est.heading == pytest.approx(geometry.wrap_angle(r * est.t_hat))
    # straight-line limit at a vanishing turn rate
    tiny = _estimate(-30000.0, 0.0, math.pi / 2, turn=1e-12)
    straight = _estimate(-30000.0, 0.0, math.pi / 2, turn=0.0)
    assert tiny.north == pytest.approx(straight.north, rel=1e-9)


def test_headings_across_180_are_wrapped():
    a = _estimate(-1000.0, -20000.0, math.radians(179.0), tgt_psi=math.radians(-179.0))
    assert a.heading_diff == pytest.approx(math.radians(-2.0))


@given(rec=st.tuples(st.floats(-1e5, 1e5), st.floats(-1e5, 1e5), st.floats(-4.0, 4.0),
                     st.floats(1.0, 400.0)),
       tgt=st.tuples(st.floats(-1e5, 1e5), st.floats(-1e5, 1e5), st.floats(-4.0, 4.0),
                     st.floats(-4.0, 4.0), st.floats(0.0, 400.0), st.floats(-0.1, 0.1)))
def test_the_laws_tuple_form_is_the_estimate_field_by_field(rec, tgt):
    """rendezvous_point (what the law calls per step) gives the values of
    estimate_rendezvous, bit for bit, in RendezvousEstimate's field order."""
    import dataclasses
    est = estimator.estimate_rendezvous(*rec, *tgt)
    values = estimator.rendezvous_point(*rec, *tgt)
    assert values == dataclasses.astuple(est)
    assert [f.name for f in dataclasses.fields(est)][:3] == ["t_hat", "east", "north"]
    twice = lambda *a: 2.0 * estimator.time_to_rendezvous(*a)   # noqa: E731
    assert estimator.rendezvous_point(*rec, *tgt, twice)[0] == \
        estimator.estimate_rendezvous(*rec, *tgt, twice).t_hat
