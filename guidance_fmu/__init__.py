"""Adaptive proportional-navigation guidance for aerial-refueling rendezvous.

Plain Python, standard library only: the FMU built from it needs nothing but a
Python interpreter.  See README.md beside this file for the equation-to-code map.
"""

from .law import (
    MODE_PN,
    MODE_PN_LOOKAHEAD,
    MODE_REORIENT,
    MODE_TURN_BACK,
    PARAMETERS,
    AircraftState,
    GuidanceOutput,
    GuidanceParams,
    NonFiniteInputError,
    ParameterSpec,
    RendezvousGuidance,
)

__all__ = [
    "MODE_PN", "MODE_PN_LOOKAHEAD", "MODE_REORIENT", "MODE_TURN_BACK", "PARAMETERS", "AircraftState",
    "GuidanceOutput", "GuidanceParams", "NonFiniteInputError", "ParameterSpec",
    "RendezvousGuidance",
]
