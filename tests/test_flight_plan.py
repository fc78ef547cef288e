import math

import pytest

from plant_models import MAX_SEGMENTS, FlightPlan, Segment


def test_empty_plan_commands_straight_flight():
    p = FlightPlan()
    assert p.commands(0.0) == (0.0, 0.0)
    assert p.commands(1e6) == (0.0, 0.0)


def test_segment_active_on_half_open_interval():
    p = FlightPlan([Segment(10.0, 5.0, 0.03, 0.2)])
    assert p.commands(9.999) == (0.0, 0.0)
    assert p.commands(10.0) == (0.03, 0.2)
    assert p.commands(14.999) == (0.03, 0.2)
    assert p.commands(15.0) == (0.0, 0.0)


def test_segments_sorted_and_adjacent_segments_allowed():
    p = FlightPlan([
        Segment(100.0, 50.0, -0.02),
        (0.0, 100.0, 0.01, 0.5),
        {"start": 200.0, "duration": 10.0, "turn_rate": 0.0, "accel": -0.3},
    ])
    assert [s.start for s in p.segments] == [0.0, 100.0, 200.0]
    assert p.commands(0.0) == (0.01, 0.5)
    assert p.commands(99.9) == (0.01, 0.5)
    assert p.commands(100.0) == (-0.02, 0.0)
    assert p.commands(160.0) == (0.0, 0.0)
    assert p.commands(205.0) == (0.0, -0.3)
    assert p.commands(210.0) == (0.0, 0.0)
    assert len(p) == 3


def test_segment_default_accel_and_end():
    s = Segment(1.0, 2.0, 0.1)
    assert s.accel == 0.0 and s.end == 3.0
    with pytest.raises(Exception):
        s.start = 5.0  # frozen


def test_overlap_rejected_with_indices():
    with pytest.raises(ValueError) as exc:
        FlightPlan([Segment(0.0, 60.0, 0.01), Segment(50.0, 10.0, 0.0)])
    msg = str(exc.value)
    assert msg.startswith("segment 1: start = 50.0")
    assert "overlaps segment 0" in msg and ">= 60.0" in msg


def test_overlap_detected_regardless_of_input_order():
    with pytest.raises(ValueError, match="segment 0: start = 50.0 s overlaps segment 1"):
        FlightPlan([Segment(50.0, 10.0, 0.0), Segment(0.0, 60.0, 0.01)])
    with pytest.raises(ValueError, match="overlaps"):
        FlightPlan([Segment(5.0, 1.0, 0.0), Segment(5.0, 1.0, 0.0)])


@pytest.mark.parametrize(
    "seg, msg",
    [
        ((-1.0, 5.0, 0.0), r"segment 1: start = -1\.0 s is out of range; allowed range is >= 0"),
        ((0.0, 0.0, 0.0), r"segment 1: duration = 0\.0 s is out of range; allowed range is > 0"),
        ((0.0, -3.0, 0.0), r"segment 1: duration = -3\.0"),
        ((0.0, 1.0, math.nan), r"segment 1: turn_rate = nan is not finite"),
        ((0.0, 1.0, 0.0, math.inf), r"segment 1: accel = inf is not finite"),
        ((math.inf, 1.0, 0.0), r"segment 1: start = inf is not finite"),
        ((1.0, 2.0), r"segment 1 has 2 values"),
    ],
)
def test_segment_validation_messages(seg, msg):
    with pytest.raises(ValueError, match=msg):
        FlightPlan([Segment(1000.0, 1.0, 0.0), seg])


def test_max_segments():
    segs = [Segment(float(i), 1.0, 0.0) for i in range(MAX_SEGMENTS)]
    assert len(FlightPlan(segs)) == MAX_SEGMENTS
    with pytest.raises(ValueError, match=f"0..{MAX_SEGMENTS}"):
        FlightPlan(segs + [Segment(1000.0, 1.0, 0.0)])


def test_commands_reject_non_finite_time():
    with pytest.raises(ValueError, match="t = nan"):
        FlightPlan().commands(math.nan)


def test_commands_take_ints_and_reject_non_finite_times():
    plan = FlightPlan([(10.0, 5.0, 0.02, 0.1)])
    assert plan.commands(12) == plan.commands(12.0) == (0.02, 0.1)
    for bad in (math.nan, math.inf, "soon"):
        with pytest.raises(ValueError, match="t = "):
            plan.commands(bad)
