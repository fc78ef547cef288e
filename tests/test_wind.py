import math

import pytest

from plant_models import MAX_POINTS, WindProfile


def test_empty_table_is_uniform_only():
    w = WindProfile(uniform_north=3.0, uniform_east=-4.0)
    for pos in [(0.0, 0.0), (1e5, -3e4), (-7.0, 2e6)]:
        assert w.at(*pos) == (3.0, -4.0)
    assert WindProfile().at(0.0, 0.0) == (0.0, 0.0)


def test_linear_interpolation_and_end_clamping():
    w = WindProfile(
        east_breakpoints=[0.0, 1000.0, 3000.0],
        north_values=[10.0, -10.0, 0.0],
        east_values=[0.0, 2.0, 4.0],
    )
    assert w.at(0.0, 0.0) == (10.0, 0.0)
    assert w.at(0.0, 500.0) == pytest.approx((0.0, 1.0))
    assert w.at(0.0, 1000.0) == pytest.approx((-10.0, 2.0))
    assert w.at(0.0, 2000.0) == pytest.approx((-5.0, 3.0))
    assert w.at(0.0, 3000.0) == (0.0, 4.0)
    # constant beyond the ends
    assert w.at(0.0, -1e6) == (10.0, 0.0)
    assert w.at(0.0, 1e6) == (0.0, 4.0)
    # north position does not matter
    assert w.at(12345.0, 2000.0) == w.at(-999.0, 2000.0)


def test_uniform_part_is_added():
    w = WindProfile([0.0, 100.0], [0.0, 10.0], [1.0, 1.0], uniform_north=2.0, uniform_east=-1.0)
    assert w.at(0.0, 50.0) == pytest.approx((7.0, 0.0))


def test_east_values_default_to_zero_and_single_point_is_constant():
    w = WindProfile([500.0], [7.5])
    assert w.at(0.0, -1e4) == (7.5, 0.0)
    assert w.at(0.0, 1e4) == (7.5, 0.0)


def test_interpolation_is_continuous_across_breakpoints():
    w = WindProfile([0.0, 10.0, 20.0], [0.0, 5.0, -5.0])
    eps = 1e-9
    for x in (0.0, 10.0, 20.0):
        lo, hi = w.at(0, x - eps)[0], w.at(0, x + eps)[0]
        assert abs(lo - hi) < 1e-8


def test_max_points_accepted_one_more_rejected():
    bps = [float(i) for i in range(MAX_POINTS)]
    WindProfile(bps, [0.0] * MAX_POINTS)
    with pytest.raises(ValueError, match=r"east_breakpoints has %d points.*0\.\.%d" % (MAX_POINTS + 1, MAX_POINTS)):
        WindProfile(bps + [MAX_POINTS + 0.0], [0.0] * (MAX_POINTS + 1))


@pytest.mark.parametrize(
    "bps, msg",
    [
        ([0.0, 10.0, 10.0], r"east_breakpoints\[2\] = 10\.0 .*strictly increasing.*> east_breakpoints\[1\] = 10\.0"),
        ([0.0, 10.0, 5.0], r"east_breakpoints\[2\] = 5\.0"),
    ],
)
def test_breakpoints_must_increase(bps, msg):
    with pytest.raises(ValueError, match=msg):
        WindProfile(bps, [0.0] * len(bps))


def test_lengths_must_match():
    with pytest.raises(ValueError, match="north_values has 1 entries but east_breakpoints has 2"):
        WindProfile([0.0, 1.0], [0.0])
    with pytest.raises(ValueError, match="east_values has 3 entries"):
        WindProfile([0.0, 1.0], [0.0, 1.0], [0.0, 0.0, 0.0])


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"east_breakpoints": [0.0, math.nan], "north_values": [0.0, 0.0]}, r"east_breakpoints\[1\]"),
        ({"east_breakpoints": [0.0], "north_values": [math.inf]}, r"north_values\[0\]"),
        ({"east_breakpoints": [0.0], "north_values": [0.0], "east_values": [math.nan]}, r"east_values\[0\]"),
        ({"uniform_north": math.nan}, "uniform_north"),
        ({"uniform_east": -math.inf}, "uniform_east"),
    ],
)
def test_non_finite_values_rejected(kwargs, name):
    with pytest.raises(ValueError, match=name + ".*not finite"):
        WindProfile(**kwargs)


def test_at_rejects_non_finite_position():
    w = WindProfile()
    with pytest.raises(ValueError, match="east"):
        w.at(0.0, math.nan)
    with pytest.raises(ValueError, match="north"):
        w.at(math.inf, 0.0)


def test_at_takes_ints_as_floats_and_names_a_bad_position():
    """The fast position check takes two finite floats; anything else is checked one
    by one, as before."""
    w = WindProfile([0.0, 10.0], [0.0, 10.0], [1.0, -1.0], uniform_north=0.5)
    assert w.at(0, 5) == w.at(0.0, 5.0) == (5.5, 0.0)
    with pytest.raises(ValueError, match="north"):
        w.at("x", 0.0)
    with pytest.raises(ValueError, match="east.*not finite"):
        w.at(0.0, -math.inf)
