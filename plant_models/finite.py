"""The plain models' check of a real input: a finite float, or a ValueError that names
the input and says what is expected."""

from __future__ import annotations

import math


def finite(name: str, value) -> float:
    """``value`` as a float; a ValueError naming ``name`` if it is not a number or not
    finite."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number; expected a finite real") from None
    if not math.isfinite(out):
        raise ValueError(f"{name} = {value!r} is not finite; expected a finite real")
    return out
