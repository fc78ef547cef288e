"""Horizontal wind field: airstreams whose strength depends on east position.

The wind is a table of (wind_north, wind_east) components against east
position, interpolated linearly between breakpoints and held constant beyond
the first and last breakpoint, plus a uniform part.  This describes north or
south flowing airstreams whose strength varies across the east axis.  Units
are m for positions and m/s for wind components.
"""

from __future__ import annotations

import bisect
import math

from .finite import finite

__all__ = ["WindProfile", "MAX_POINTS", "airstream_table"]

#: Largest table accepted.  The WindField FMU exposes exactly this many
#: breakpoint parameters, so every valid profile fits into the FMU.
MAX_POINTS = 32


#: Shortest shear (the ramp between a north and a south airstream) of
#: :func:`airstream_table`, as a fraction of the half wavelength: its square wave
#: (``shape = 1``) is a trapezoid with ramps this steep.
MIN_RAMP = 0.05


def airstream_table(strength, wavelength, phase_deg=0.0, shape=0.0, east_min=-1.0,
                    east_max=1.0, max_points: int = MAX_POINTS):
    """Breakpoints and north components of alternating north/south airstreams.

    A periodic profile of east position ``e``, peak ``strength`` (north wind at a
    north airstream's centre, ``-strength`` at a south one's), period ``wavelength``,
    a north airstream centred at ``e = wavelength * phase_deg / 360`` (and every
    wavelength from there).  ``shape`` in [0, 1] is the width of the shears: 0 gives
    the triangle wave (the wind changes linearly across the whole half wavelength),
    1 the trapezoid whose shears take :data:`MIN_RAMP` of it (nearly a square wave:
    broad airstreams with thin shears between them); in between the ramp is
    ``1 - shape * (1 - MIN_RAMP)`` of the half wavelength.

    The breakpoints (the corners of the wave, interpolated linearly by
    :class:`WindProfile`) cover [east_min, east_max], with the wave's value at both
    ends; beyond, the profile holds its end values.  When that takes more than
    ``max_points`` breakpoints the covered interval is shrunk about its centre until
    they fit.  Lengths in any one unit, speeds in any one unit; returns
    ``(breakpoints, north_values)``, two lists of equal length.
    """
    strength = finite("strength", strength)
    wavelength = finite("wavelength", wavelength)
    phase_deg = finite("phase_deg", phase_deg)
    shape = finite("shape", shape)
    lo, hi = finite("east_min", east_min), finite("east_max", east_max)
    if not wavelength > 0.0:
        raise ValueError(f"wavelength = {wavelength!r} is out of range; allowed range is > 0")
    if not 0.0 <= shape <= 1.0:
        raise ValueError(f"shape = {shape!r} is out of range; allowed range is [0, 1]")
    if not hi > lo:
        raise ValueError(f"east_max = {hi!r} is out of range; allowed range is > east_min = {lo!r}")
    if not max_points >= 2:
        raise ValueError(f"max_points = {max_points!r} is out of range; allowed range is >= 2")
    half = 0.5 * wavelength
    ramp = (1.0 - shape * (1.0 - MIN_RAMP)) * half     # width of one shear
    centre = wavelength * phase_deg / 360.0           # a north airstream's centre
    plateau = 0.5 * (half - ramp)                      # half width of the flat top

    def value(e: float) -> float:
        # distance from the nearest north-airstream centre, folded into [0, half]
        d = abs((e - centre + half) % wavelength - half)
        if d <= plateau:
            return strength
        if d >= half - plateau:
            return -strength
        return strength * (1.0 - 2.0 * (d - plateau) / ramp)

    # corners of the wave, relative to a centre: +-plateau (top), half +- plateau (bottom)
    offsets = sorted({round(x, 9) for x in (-plateau, plateau, half - plateau, half + plateau)
                      if -plateau <= x < wavelength - plateau})
    while True:
        k0 = math.floor((lo - centre) / wavelength) - 1
        k1 = math.ceil((hi - centre) / wavelength) + 1
        corners = [centre + k * wavelength + off for k in range(k0, k1 + 1) for off in offsets]
        inner = sorted(c for c in corners if lo < c < hi)
        points = [lo] + inner + [hi]
        if len(points) <= max_points:
            break
        shrink = 0.5 * min(wavelength / len(offsets), (hi - lo) / 4.0)
        lo, hi = lo + shrink, hi - shrink
    return points, [round(value(e), 12) for e in points]


class WindProfile:
    """Wind components as a function of east position plus a uniform wind.

    Parameters
    ----------
    east_breakpoints:
        East positions of the table, m, strictly increasing (0..MAX_POINTS
        entries).
    north_values:
        Wind north component at each breakpoint, m/s.
    east_values:
        Wind east component at each breakpoint, m/s (None = all zero).
    uniform_north, uniform_east:
        Uniform wind added everywhere, m/s.
    """

    def __init__(
        self,
        east_breakpoints=(),
        north_values=(),
        east_values=None,
        uniform_north: float = 0.0,
        uniform_east: float = 0.0,
    ) -> None:
        bps = list(east_breakpoints)
        n_vals = list(north_values)
        e_vals = [0.0] * len(bps) if east_values is None else list(east_values)
        if len(bps) > MAX_POINTS:
            raise ValueError(
                f"east_breakpoints has {len(bps)} points; allowed range is 0..{MAX_POINTS}"
            )
        if len(n_vals) != len(bps):
            raise ValueError(
                f"north_values has {len(n_vals)} entries but east_breakpoints has "
                f"{len(bps)}; the lengths must be equal"
            )
        if len(e_vals) != len(bps):
            raise ValueError(
                f"east_values has {len(e_vals)} entries but east_breakpoints has "
                f"{len(bps)}; the lengths must be equal"
            )
        self.east_breakpoints = tuple(finite(f"east_breakpoints[{i}]", v) for i, v in enumerate(bps))
        self.north_values = tuple(finite(f"north_values[{i}]", v) for i, v in enumerate(n_vals))
        self.east_values = tuple(finite(f"east_values[{i}]", v) for i, v in enumerate(e_vals))
        for i in range(1, len(self.east_breakpoints)):
            prev, cur = self.east_breakpoints[i - 1], self.east_breakpoints[i]
            if not cur > prev:
                raise ValueError(
                    f"east_breakpoints[{i}] = {cur!r} is out of range; breakpoints must be "
                    f"strictly increasing, allowed range is > east_breakpoints[{i - 1}] = {prev!r}"
                )
        self.uniform_north = finite("uniform_north", uniform_north)
        self.uniform_east = finite("uniform_east", uniform_east)

    def at(self, north: float, east: float) -> tuple[float, float]:
        """Wind (north, east) components in m/s at the given position in m."""
        if not (type(north) is float and type(east) is float and north - north == 0.0
                and east - east == 0.0):
            finite("north", north)     # not two finite floats: check, naming the input
            east = finite("east", east)
        # the table (runs once per aircraft and step: one method, names bound locally)
        bps = self.east_breakpoints
        if not bps:
            wn, we = 0.0, 0.0
        elif east <= bps[0]:
            wn, we = self.north_values[0], self.east_values[0]
        elif east >= bps[-1]:
            wn, we = self.north_values[-1], self.east_values[-1]
        else:
            i = bisect.bisect_right(bps, east)  # bps[i-1] <= east < bps[i]
            x0 = bps[i - 1]
            f = (east - x0) / (bps[i] - x0)
            nv = self.north_values
            ev = self.east_values
            wn = nv[i - 1] + f * (nv[i] - nv[i - 1])
            we = ev[i - 1] + f * (ev[i] - ev[i - 1])
        return wn + self.uniform_north, we + self.uniform_east

    def __repr__(self) -> str:
        return (
            f"WindProfile(east_breakpoints={self.east_breakpoints!r}, "
            f"north_values={self.north_values!r}, east_values={self.east_values!r}, "
            f"uniform_north={self.uniform_north!r}, uniform_east={self.uniform_east!r})"
        )
