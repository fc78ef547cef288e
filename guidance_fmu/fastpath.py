"""Cheap forms of two standard idioms, for the law's per-step path.

:func:`fast_init`: frozen dataclasses that are cheap to create.  The guidance law makes a few frozen dataclasses on every update (the two aircraft
states, the rendezvous estimate, the output).  The ``__init__`` that
``dataclass(frozen=True)`` writes sets each field through ``object.__setattr__``:
about 1.9 us for the 16 fields of ``GuidanceOutput`` on this project's machine
(Python 3.11), against 0.5 us for one that gives the instance a ``__dict__`` of its
own, made as one dict display.  That fresh dict also keeps reading the fields cheap:
Python 3.11 specialises attribute reads from such a dict (11 ns a read here), not
from the key-sharing dict that filling ``self.__dict__`` item by item leaves (47 ns).
:func:`fast_init` gives a frozen dataclass that second ``__init__``; the
class stays what it was: frozen (assignment raises ``FrozenInstanceError``), with
the same fields, defaults, ``==``, ``hash``, ``repr`` and ``dataclasses.replace``.

Only for dataclasses with plain fields: no ``__post_init__``, no ``field(init=False)``,
no default factories, no slots (checked).

:func:`clamp`: ``min(max(x, low), high)`` with the same result for every input
(NaN and signed zeros included), without the builtins' generic argument handling:
0.36 us for the pair of builtins on this project's machine, about 0.1 us here.
"""

from __future__ import annotations

import dataclasses

__all__ = ["clamp", "fast_init"]


def fast_init(cls):
    """Class decorator, applied over ``@dataclass(frozen=True)``: replace the
    generated ``__init__`` by one that sets ``__dict__`` to a dict of the arguments."""
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen:
        raise TypeError(f"{cls.__name__}: fast_init needs a frozen dataclass")
    if hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"):
        raise TypeError(f"{cls.__name__}: fast_init does not support __post_init__ or slots")
    args, items, defaults = [], [], {}
    for f in dataclasses.fields(cls):
        if not f.init or f.default_factory is not dataclasses.MISSING:
            raise TypeError(f"{cls.__name__}.{f.name}: fast_init supports plain fields only")
        if f.default is dataclasses.MISSING:
            args.append(f.name)
        else:
            defaults[f"_default_{f.name}"] = f.default
            args.append(f"{f.name}=_default_{f.name}")
        items.append(f"{f.name!r}: {f.name}")
    source = (f"def __init__(self, {', '.join(args)}):\n"
              f"    _object_setattr(self, '__dict__', {{{', '.join(items)}}})\n")
    namespace = dict(defaults, _object_setattr=object.__setattr__)
    exec(source, namespace)      # noqa: S102 - the source is built from field names only
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init
    return cls


def clamp(x, low, high):
    """``min(max(x, low), high)``, the same value in every case: ``max(x, low)`` is
    ``low`` only if ``low > x``, then ``min(m, high)`` is ``high`` only if
    ``high < m`` (so NaN stays NaN, as with the builtins)."""
    m = low if low > x else x
    return high if high < m else m
