"""Stands in for numpy inside a self-contained JSBSimAircraft.fmu.

jsbsim's compiled module imports numpy when it is loaded, and uses it only in the
functions that return matrices and vectors as arrays (``get_Tl2b``, ``get_forces``,
the linearisation's ``system_matrix`` and the like), which the FMU never calls.
Bundling numpy (70 MB installed) for an import would triple the FMU, so the FMU
carries this module under numpy's name instead.  Anything taken from it raises
ImportError saying so.  In a host that runs its own Python (fmpy) the FMU uses that
Python's packages and this module is not on the path.
"""

__version__ = "0"


def __getattr__(name):
    raise ImportError(
        f"numpy.{name}: this self-contained FMU carries no numpy (only this placeholder, "
        f"for jsbsim's import); the jsbsim functions that return arrays are not "
        f"available in it")
