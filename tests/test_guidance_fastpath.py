"""The law's per-step shortcuts (guidance_fmu/fastpath.py and the input check of
RendezvousGuidance.update) give the same results and the same errors as the plain
forms they replace."""

import dataclasses
import math

import pytest
from hypothesis import given, settings, strategies as st

from guidance_fmu import AircraftState, GuidanceOutput, NonFiniteInputError, RendezvousGuidance
from guidance_fmu.estimator import RendezvousEstimate
from guidance_fmu.fastpath import clamp, fast_init

SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 1e308]


def _same(a, b):
    """Equal as floats, NaN to NaN, and with the same sign of zero."""
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@pytest.mark.parametrize("x", SPECIAL)
@pytest.mark.parametrize("low", SPECIAL)
@pytest.mark.parametrize("high", SPECIAL)
def test_clamp_is_min_of_max_for_special_values(x, low, high):
    assert _same(clamp(x, low, high), min(max(x, low), high))


@given(st.floats(allow_nan=True), st.floats(allow_nan=True), st.floats(allow_nan=True))
@settings(max_examples=500, deadline=None)
def test_clamp_is_min_of_max(x, low, high):
    assert _same(clamp(x, low, high), min(max(x, low), high))


@pytest.mark.parametrize("cls", [AircraftState, GuidanceOutput, RendezvousEstimate])
def test_fast_init_records_stay_frozen_dataclasses(cls):
    fields = dataclasses.fields(cls)
    values = [float(i) + 0.5 for i in range(len(fields))]
    a, b = cls(*values), cls(**{f.name: v for f, v in zip(fields, values)})
    assert a == b and hash(a) == hash(b)
    assert [getattr(a, f.name) for f in fields] == values
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(a, fields[0].name, 1.0)
    assert dataclasses.replace(a, **{fields[0].name: -1.0}) != a
    assert repr(a).startswith(cls.__name__ + "(")
    with pytest.raises(TypeError):
        cls(*values, 0.0)           # one argument too many, as with dataclass' own


def test_fast_init_keeps_defaults():
    s = AircraftState(1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert s.turn_rate == 0.0


def test_fast_init_refuses_what_it_does_not_support():
    @dataclasses.dataclass
    class Mutable:
        x: float
    with pytest.raises(TypeError, match="frozen"):
        fast_init(Mutable)

    @dataclasses.dataclass(frozen=True)
    class Post:
        x: float

        def __post_init__(self):
            pass
    with pytest.raises(TypeError, match="__post_init__"):
        fast_init(Post)


def test_finite_inputs_whose_sum_overflows_are_accepted():
    """The one-sum check falls back to the field-by-field check: 1e308 + 1e308 is
    infinite, but every input is finite, so the update goes on."""
    rec = AircraftState(1e308, 1e308, 200.0, 0.0, 0.0, 200.0)
    tnk = AircraftState(0.0, 0.0, 200.0, 0.0, 0.0, 200.0)
    out = RendezvousGuidance().update(rec, tnk, 0.0125)
    assert isinstance(out, GuidanceOutput)


def test_the_first_non_finite_input_is_named_when_several_are():
    rec = AircraftState(0.0, math.inf, 200.0, 0.0, 0.0, 200.0)
    tnk = AircraftState(math.nan, 0.0, 200.0, 0.0, 0.0, 200.0)
    with pytest.raises(NonFiniteInputError, match=r"receiver\.east"):
        RendezvousGuidance().update(rec, tnk, 0.0125)
