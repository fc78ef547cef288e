"""The SI units the FMUs use, with their base-unit exponents: stated once.

Bundled beside every FMU script (as the top-level module ``rendezvous_units``).
The FMI 2.0 build writes ``UnitDefinitions`` from it (:mod:`fmus.build`); the
FMI 3.0 guidance script registers its units from it.  Standard library only.
"""

#: unit -> {SI base unit: exponent}; "1" is dimensionless.
UNIT_EXPONENTS = {
    "1": {},
    "m": {"m": 1},
    "s": {"s": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/m": {"m": -1},
}
