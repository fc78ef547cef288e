"""Python half of the project's FMI 2.0 co-simulation binary.

The C side (``fmus/native/fmi2_python.c``, the FMU's ``binaries/linux64/<model>.so``)
exports the FMI 2.0 functions, finds or starts a Python runtime and owns every C
pointer (instances, FMU state handles, strings).  This module, bundled as
``resources/rendezvous_fmi2_bridge.py``, is what is FMI 2.0 of the Python half: the
functions' names and the calls whose arguments are FMI 2.0's (``fmi2SetupExperiment``,
``fmi2EnterInitializationMode``) and the getters and setters by FMI 2.0's type names.
Everything else (the life cycle and its one table of allowed states, the statuses,
the values kept in C, the FMU states) is the same for both FMI versions and lives in
``resources/rendezvous_fmi_bridge_common.py`` (``fmus/fmi_bridge_common.py``).

Every method the C side calls returns an ``int`` status, or, for the ones that
return a value (getters, states, bytes), the value or None on failure (then
fmi2Error, with the reason logged).
"""

from __future__ import annotations

import importlib.util
import os


def _load_common():
    """The shared bridge module from this file's folder (bundled or source name)."""
    here = os.path.dirname(os.path.abspath(__file__))
    for name in ("rendezvous_fmi_bridge_common.py", "fmi_bridge_common.py"):
        path = os.path.join(here, name)
        if os.path.isfile(path):
            spec = importlib.util.spec_from_file_location("rendezvous_fmi_bridge_common", path)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            return module
    raise ImportError(f"rendezvous_fmi_bridge_common.py is missing next to {__file__}")


_common = _load_common()
OK, DISCARD, ERROR = _common.OK, _common.DISCARD, _common.ERROR
INSTANTIATED, INITIALIZATION, STEP, TERMINATED = STATES = _common.STATES
#: The life cycle (the table both FMI versions share, named without the "fmi2").
ALLOWED = _common.ALLOWED


class Instance(_common.InstanceBase):
    """One FMI 2.0 co-simulation instance: the slave object and its life cycle."""

    PREFIX = "fmi2"
    STATE_FUNCTIONS = ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2SerializeFMUstate",
                       "fmi2DeSerializeFMUstate")

    def setup_experiment(self, tolerance, start, stop):
        return self._start("SetupExperiment", start, stop, tolerance)

    def enter_initialization_mode(self):
        return self.call("EnterInitializationMode", self.slave.enter_initialization_mode,
                         new_state=INITIALIZATION)

    get_integer = _common.getter("integer", "Integer")
    get_boolean = _common.getter("boolean", "Boolean")
    get_string = _common.getter("string", "String")
    set_integer = _common.setter("integer", "Integer")
    set_boolean = _common.setter("boolean", "Boolean")
    set_string = _common.setter("string", "String")


def new_instance(*args):
    """(Instance, None), or (None, what went wrong with its traceback): the C side's
    fmi2Instantiate."""
    return _common.new_instance(Instance, *args)
