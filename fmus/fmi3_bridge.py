"""Python half of the project's FMI 3.0 co-simulation binary.

The C side (``fmus/native/fmi3_python.c``, the FMU's
``binaries/x86_64-linux/<model>.so``) exports the FMI 3.0 functions, finds or starts
a Python runtime and owns every C pointer.  This module, bundled as
``resources/rendezvous_fmi3_bridge.py``, is what is FMI 3.0 of the Python half: the
functions' names, ``fmi3EnterInitializationMode`` (which takes the experiment), and
the getters and setters by FMI 3.0's type names (``Float64``, ``Int32``,
``Boolean``, ``String``: the FMU base's Real, Integer, Boolean and String variables).
The slave is the same FMU base slave as in the FMU's FMI 2.0 build; everything else
is shared with the FMI 2.0 bridge (``fmus/fmi_bridge_common.py``).

Every method the C side calls returns an ``int`` status, or, for the ones that
return a value (getters, states, bytes), the value or None on failure (then
fmi3Error, with the reason logged).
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
#: The life cycle (the table both FMI versions share, named without the "fmi3").
ALLOWED = _common.ALLOWED


class Instance(_common.InstanceBase):
    """One FMI 3.0 co-simulation instance (without event mode): the slave object and
    its life cycle."""

    PREFIX = "fmi3"
    STATE_FUNCTIONS = ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3SerializeFMUState",
                       "fmi3DeserializeFMUState")
    REAL_GET, REAL_SET = "GetFloat64", "SetFloat64"

    def enter_initialization_mode(self, tolerance, start, stop):
        status = self._start("EnterInitializationMode", start, stop, tolerance)
        if status != OK:
            return status
        return self.call("EnterInitializationMode", self.slave.enter_initialization_mode,
                         new_state=INITIALIZATION)

    def get_float64(self, vrs):         # hot: called every step
        try:
            return self.slave.get_real(vrs)
        except BaseException as exc:
            if self.time_vr not in vrs:
                self.failed("fmi3GetFloat64", exc)
                return None
        # the independent variable among them: the instance's time
        time = self.time if self.time is not None else 0.0
        values = self.get_real([vr for vr in vrs if vr != self.time_vr])
        if values is None:
            return None
        values = iter(values)
        return [time if vr == self.time_vr else next(values) for vr in vrs]

    def set_float64(self, vrs, values):  # hot: called every step
        if self.time_vr in vrs and self.state != TERMINATED:
            self.log(ERROR, "fmi3SetFloat64: time is the independent variable and cannot be "
                            "set (it advances with fmi3DoStep); nothing set")
            return ERROR
        return self.set_real(vrs, values)

    def create(self, **kwargs):
        slave = super().create(**kwargs)
        slave.fmi_prefix = self.PREFIX
        #: the independent variable's value reference (fmus/fmi3_description.py:
        #: the one after the FMU's variables, which pythonfmu numbers from 0)
        self.time_vr = len(slave.vars)
        return slave
    get_int32 = _common.getter("integer", "Int32")
    get_boolean = _common.getter("boolean", "Boolean")
    get_string = _common.getter("string", "String")
    set_int32 = _common.setter("integer", "Int32")
    set_boolean = _common.setter("boolean", "Boolean")
    set_string = _common.setter("string", "String")


def new_instance(*args):
    """(Instance, None), or (None, what went wrong with its traceback): the C side's
    fmi3InstantiateCoSimulation."""
    return _common.new_instance(Instance, *args)
