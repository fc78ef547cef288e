"""Time schedule of heading-rate and acceleration commands (the tanker's plan).

A plan is a list of non-overlapping segments.  During a segment
(``start <= t < start + duration``) the plan commands the segment's turn rate
(rad/s, positive = clockwise, i.e. a right turn) and acceleration (m/s2);
outside every segment it commands straight, unaccelerated flight.

A boundary within :data:`TIME_TOLERANCE` (relative, at least 1 s scale) of the time
asked counts as reached.  A master that accumulates time (``t += h``, as Ecos does)
is about 1e-12 s early after 30 s at 80 Hz; with the tolerance its tanker starts and
ends a turn on the same step as a master that computes ``t = k * h``.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

from .finite import finite

__all__ = ["Segment", "FlightPlan", "MAX_SEGMENTS"]

#: Largest number of segments.  The FlightPlan FMU exposes exactly this many
#: segment parameter groups.
MAX_SEGMENTS = 32

#: Relative tolerance on segment boundaries (see the module docstring).
TIME_TOLERANCE = 1e-9

_FIELDS = ("start", "duration", "turn_rate", "accel")


@dataclass(frozen=True)
class Segment:
    """One constant-command interval of a flight plan."""

    start: float  # s
    duration: float  # s
    turn_rate: float  # rad/s, + = clockwise (right turn)
    accel: float = 0.0  # m/s2

    @property
    def end(self) -> float:
        """End time of the segment (exclusive), s."""
        return self.start + self.duration


def _as_segment(index: int, item) -> Segment:
    if isinstance(item, Segment):
        raw = (item.start, item.duration, item.turn_rate, item.accel)
    elif isinstance(item, dict):
        unknown = set(item) - set(_FIELDS)
        if unknown:
            raise ValueError(f"segment {index}: unknown fields {sorted(unknown)}; expected {_FIELDS}")
        raw = tuple(item.get(f, 0.0 if f == "accel" else None) for f in _FIELDS)
    else:
        raw = tuple(item)
        if len(raw) == 3:
            raw = raw + (0.0,)
        if len(raw) != 4:
            raise ValueError(
                f"segment {index} has {len(raw)} values; expected 3 or 4 "
                f"(start, duration, turn_rate[, accel])"
            )
    values = []
    for field, value in zip(_FIELDS, raw):
        if value is None:
            raise ValueError(f"segment {index}: field {field} is missing")
        values.append(finite(f"segment {index}: {field}", value))
    start, duration, turn_rate, accel = values
    if not start >= 0.0:
        raise ValueError(f"segment {index}: start = {start!r} s is out of range; allowed range is >= 0")
    if not duration > 0.0:
        raise ValueError(
            f"segment {index}: duration = {duration!r} s is out of range; allowed range is > 0"
        )
    return Segment(start, duration, turn_rate, accel)


class FlightPlan:
    """Piecewise-constant command schedule built from :class:`Segment` items.

    ``segments`` may hold Segment objects, (start, duration, turn_rate[, accel])
    tuples or dicts with those keys.  They are sorted by start time and must
    not overlap (a segment may start exactly where the previous one ends).
    """

    def __init__(self, segments=()) -> None:
        items = list(segments)
        if len(items) > MAX_SEGMENTS:
            raise ValueError(
                f"flight plan has {len(items)} segments; allowed range is 0..{MAX_SEGMENTS}"
            )
        checked = [(_as_segment(i, item), i) for i, item in enumerate(items)]
        checked.sort(key=lambda pair: pair[0].start)
        for (prev, i_prev), (cur, i_cur) in zip(checked, checked[1:]):
            if cur.start < prev.end:
                raise ValueError(
                    f"segment {i_cur}: start = {cur.start!r} s overlaps segment {i_prev} "
                    f"(start {prev.start!r} s, duration {prev.duration!r} s); allowed range is "
                    f">= {prev.end!r} s (the end of segment {i_prev})"
                )
        self.segments: tuple[Segment, ...] = tuple(seg for seg, _ in checked)
        self._starts = [seg.start for seg in self.segments]

    def active_segment(self, t: float):
        """The segment active at time ``t`` (s), or None."""
        if not (type(t) is float and t - t == 0.0):     # not a finite float: check
            t = finite("t", t)
        scale = abs(t)
        t += TIME_TOLERANCE * (scale if scale > 1.0 else 1.0)   # max(1.0, abs(t))
        i = bisect.bisect_right(self._starts, t) - 1
        if i < 0:
            return None
        seg = self.segments[i]
        if seg.start <= t < seg.start + seg.duration:
            return seg
        return None

    def commands(self, t: float) -> tuple[float, float]:
        """(heading_rate_cmd rad/s, acceleration_cmd m/s2) at time ``t`` (s)."""
        seg = self.active_segment(t)
        if seg is None:
            return 0.0, 0.0
        return seg.turn_rate, seg.accel

    def __len__(self) -> int:
        return len(self.segments)

    def __repr__(self) -> str:
        return f"FlightPlan({list(self.segments)!r})"
