"""Stands in for numpy inside a self-contained JSBSimAircraft.fmu whose Python has none.

jsbsim's compiled module imports numpy when it is loaded, and uses it only in the
functions that return matrices and vectors as arrays (``get_Tl2b``, ``get_forces``,
the linearisation's ``system_matrix`` and the like), which the FMU never calls.
Bundling numpy (70 MB installed) for an import would triple the FMU, so the FMU
carries this module instead.  Anything taken from it raises ImportError saying so.
It is never on a path: the FMU's bridge (``import_own_packages``) puts it under
numpy's name only while it imports jsbsim, only when the Python running the FMU has
no numpy (its own interpreter in a host without Python), and takes it away after;
a host's real numpy is never replaced.
"""

__version__ = "0"


def __getattr__(name):
    raise ImportError(
        f"numpy.{name}: this self-contained FMU carries no numpy (only this placeholder, "
        f"for jsbsim's import); the jsbsim functions that return arrays are not "
        f"available in it")
