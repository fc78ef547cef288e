"""One FMU instance under fmpy, FMI 2.0 or FMI 3.0: the master's access to a slave.

The master (:mod:`cosim.master`) talks to every instance through a :class:`Slave`:
:func:`open_slave` reads the FMI version from the instance's model description and
gives a :class:`Slave2` (fmpy's ``FMU2Slave``) or a :class:`Slave3` (``FMU3Slave``), so
one system may mix both.  What differs between the versions lives here alone:

- the variable types: FMI 2.0 ``Real``/``Integer``/``Boolean``/``String``, FMI 3.0
  ``Float64``/``Int32``/``Boolean``/``String``, both seen by the master as the kinds
  :data:`FLOAT`, :data:`INT`, :data:`BOOL`, :data:`STRING` (:func:`kind_of`);
- the life cycle: FMI 2.0 ``fmi2SetupExperiment`` then ``fmi2EnterInitializationMode``,
  FMI 3.0 ``fmi3EnterInitializationMode`` with the start time;
- the log: FMI 2.0's callback takes a printf format (formatted by a private copy of
  fmpy's logger proxy per instance), FMI 3.0's a finished message;
- the per-step functions: their names (:attr:`Slave.FUNCTIONS`), their signatures
  (FMI 3.0 getters and setters also take the number of values, ``fmi3DoStep`` has four
  out-arguments), the C type of a Boolean (``int`` in FMI 2.0, ``bool`` in FMI 3.0).

Per step a slave gives bare ctypes functions (:meth:`Slave.bare`: no argtypes, called
with ctypes objects only, which costs fewer instructions than fmpy's wrappers) and a
``do_step(component, t, h)`` that returns the FMI status.
"""

from __future__ import annotations

import abc
import atexit
import ctypes
import importlib
import os
import shutil
import threading
from ctypes import byref, c_bool, c_double, c_int
from typing import Callable

from fmus import scratch

#: FMI status names by value (both versions: OK, Warning, Discard, Error, Fatal, and
#: FMI 2.0's Pending).
STATUS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]
#: The status a step gets when an FMI 3.0 FMU's fmi3DoStep sets terminateSimulation
#: (the run cannot go on; the C loop does the same).
DISCARD = 2

#: The kinds of variable the master handles, whatever the FMI version calls them.
FLOAT, INT, BOOL, STRING = "float", "int", "bool", "string"


def kind_of(variable) -> str | None:
    """The master's kind of an fmpy model variable (None: a type it does not handle,
    such as FMI 3.0's ``Float32`` or ``UInt8``)."""
    return _KINDS.get(variable.type)


#: The FMI versions this master runs.
VERSIONS = (2, 3)


def version_of(model_description) -> int:
    """2 or 3, from the description's ``fmiVersion`` ("2.0", "3.0"); ValueError
    otherwise."""
    text = str(getattr(model_description, "fmiVersion", ""))
    major = text.split(".", 1)[0]
    if major.isdigit() and int(major) in VERSIONS:
        return int(major)
    raise ValueError(f"fmiVersion {text!r}: this master runs FMI 2.0 and FMI 3.0 "
                     f"co-simulation FMUs")


# --- FMI 2.0's logger: one private proxy per instance ----------------------------------
# fmpy's native proxy (fmpy/logging/logging.c) formats the FMU's printf-style message and
# its variadic arguments with vsnprintf into a 2048-byte buffer, then calls ONE logger held
# in a C static: the last one registered wins, so with several instances every message
# went to the last-created instance.  Each instance here gets a private copy of that
# library (its own static, hence its own logger): the same formatting, no shared logger.
# Copies are reused once their instance is freed.
_PROXY_FREE: list = []
_PROXY_LOCK = threading.Lock()


def _load_private_proxy():
    """A fresh copy of fmpy's logger proxy library, or None if it cannot be had."""
    try:
        import fmpy.logging as fl
        source = fl.logging._name
        scratch_dir = scratch.Folder("rendezvous-logproxy-")
        folder = scratch_dir.path
        try:
            copy = os.path.join(folder, os.path.basename(source))
            shutil.copyfile(source, copy)
            lib = ctypes.CDLL(copy)
        finally:   # the mapping outlives the file on POSIX; elsewhere, at exit
            scratch_dir.remove()
            if os.path.exists(folder):
                atexit.register(shutil.rmtree, folder, True)
        fn = lib.addLoggerProxy
        fn.argtypes = [ctypes.c_void_p]
        fn.restype = None
        return fn
    except Exception:
        return None


def acquire_proxy():
    """A logger proxy of its own for one FMI 2.0 instance (None if none can be had)."""
    with _PROXY_LOCK:
        if _PROXY_FREE:
            return _PROXY_FREE.pop()
    return _load_private_proxy()


def release_proxy(proxy) -> None:
    """Give a proxy back for a later instance."""
    if proxy is not None:
        with _PROXY_LOCK:
            _PROXY_FREE.append(proxy)


def _unescape(message: str) -> str:
    """A printf format without arguments, as text (used when no proxy is available)."""
    return message.replace("%%", "%")


class Slave(abc.ABC):
    """One instance of an FMU (extracted in ``unzip_dir``) under fmpy.

    ``log(line)`` receives every message the FMU logs, as ``[STATUS] text``.  The
    methods raise fmpy's exceptions (``FMICallException`` for a status worse than
    warning); the master turns them into its own failures."""

    #: the FMI version: 2 or 3
    version: int
    #: the version's type name of each kind (FMI 2.0 ``Real``, FMI 3.0 ``Float64``, ...):
    #: the FMI functions and fmpy's methods that get and set a kind are named after it
    TYPE_NAMES: dict
    #: the C type of an FMI Boolean
    BOOL_CTYPE: type
    #: the per-step FMI functions, in the order the C step loop takes them: set the
    #: Float inputs, do the step, get the Float, Integer and Boolean outputs (derived
    #: from the version and its type names)
    FUNCTIONS: tuple

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        fmi, names = f"fmi{cls.version}", cls.TYPE_NAMES
        cls.FUNCTIONS = (f"{fmi}Set{names[FLOAT]}", f"{fmi}DoStep", f"{fmi}Get{names[FLOAT]}",
                         f"{fmi}Get{names[INT]}", f"{fmi}Get{names[BOOL]}")

    def __init__(self, model_description, unzip_dir: str, instance_name: str,
                 log: Callable[[str], None]):
        self.name = instance_name
        self._log = log
        self.fmu = self._open(model_description, unzip_dir, instance_name)

    def _open(self, md, unzip_dir: str, instance_name: str):
        """The fmpy slave object (the FMU's library loaded, not instantiated):
        ``fmpy.fmi2.FMU2Slave`` or ``fmpy.fmi3.FMU3Slave``."""
        cls = getattr(importlib.import_module(f"fmpy.fmi{self.version}"),
                      f"FMU{self.version}Slave")
        return cls(guid=md.guid, unzipDirectory=unzip_dir,
                   modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)

    @property
    def component(self):
        """The instance handle (None before instantiate and after free)."""
        return self.fmu.component

    @abc.abstractmethod
    def instantiate(self) -> None:
        """Instantiate as a co-simulation slave with logging on."""

    @abc.abstractmethod
    def initialization_calls(self, start_time: float) -> list:
        """``(call name, function, arguments)`` that set up the experiment at
        ``start_time`` and enter Initialization Mode, in order."""

    def _on_log(self, *args) -> None:
        """The FMU's log callback: ``log`` gets the message as ``[STATUS] text``.  It runs
        inside the FMU's C code, so no exception may leave it."""
        try:
            status, text = self._message(*args)
            label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
            self._log(f"[{label}] {text}")
        except BaseException:   # never let an exception unwind into the FMU's C code
            pass

    @abc.abstractmethod
    def _message(self, *args) -> tuple[int, str]:
        """The status and the text of one logged message, from the arguments of the
        version's log callback."""

    def setter(self, kind: str) -> Callable[[list, list], None]:
        """fmpy's ``set...(value references, values)`` of ``kind``."""
        return getattr(self.fmu, "set" + self.TYPE_NAMES[kind])

    def getter(self, kind: str) -> Callable[[list], list]:
        """fmpy's ``get...(value references)`` of ``kind``."""
        return getattr(self.fmu, "get" + self.TYPE_NAMES[kind])

    def free(self) -> None:
        """Terminate and free the instance (once; errors ignored)."""
        if getattr(self.fmu, "component", None) is not None:
            for fn in (self.fmu.terminate, self.fmu.freeInstance):
                try:
                    fn()
                except Exception:
                    pass
        self.fmu.component = None

    # --- per step --------------------------------------------------------------
    def bare(self, function: str):
        """The FMI function ``function`` of the FMU's library as a fresh ctypes
        function with no argtypes (status as int), or None if the slave has no
        loaded library."""
        dll = getattr(self.fmu, "dll", None)
        if dll is None:
            return None
        fn = dll[function]
        fn.restype = c_int
        fn.argtypes = None
        return fn

    @abc.abstractmethod
    def float_call(self, function: str):
        """``f(component, vrs, n, values)`` -> status: the bare getter or setter
        ``function`` (one of :attr:`FUNCTIONS`) with the FMI 2.0 argument list."""

    @abc.abstractmethod
    def step_call(self) -> Callable[[object, float, float, int], int]:
        """``do_step(component, t, h, no_set_state_prior)`` -> status, the handle as
        fmpy holds it (FMI 2.0's own argument list)."""


class Slave2(Slave):
    """An FMI 2.0 instance (fmpy's FMU2Slave)."""

    version = 2
    TYPE_NAMES = {FLOAT: "Real", INT: "Integer", BOOL: "Boolean", STRING: "String"}
    BOOL_CTYPE = c_int

    def instantiate(self) -> None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        # this instance's own callbacks and logger (see acquire_proxy)
        self._callbacks = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._callbacks.logger = self._logger
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._proxy = acquire_proxy()
        if self._proxy is not None:
            self._proxy(byref(self._callbacks))
        self._formatted = self._proxy is not None
        self.fmu.instantiate(False, self._callbacks, True)

    def _message(self, env, instance_name, status, category, message):
        text = (message or b"").decode("utf-8", "replace")
        if not self._formatted:
            text = _unescape(text)
        who = (instance_name or b"").decode("utf-8", "replace")
        if who and who != self.name:
            text = f"({who}) {text}"
        return status, text

    def initialization_calls(self, start_time):
        return [("setupExperiment", self.fmu.setupExperiment, (None, start_time)),
                ("enterInitializationMode", self.fmu.enterInitializationMode, ())]

    def free(self) -> None:
        super().free()
        proxy, self._proxy = getattr(self, "_proxy", None), None
        release_proxy(proxy)

    def float_call(self, function):
        return self.bare(function)

    def step_call(self):
        return self.fmu._functions["fmi2DoStep"]


class Slave3(Slave):
    """An FMI 3.0 instance (fmpy's FMU3Slave), instantiated without event mode and
    without early return."""

    version = 3
    TYPE_NAMES = {FLOAT: "Float64", INT: "Int32", BOOL: "Boolean", STRING: "String"}
    BOOL_CTYPE = c_bool

    def instantiate(self) -> None:
        self.fmu.instantiate(visible=False, loggingOn=True, logMessage=self._on_log)

    def _message(self, env, status, category, message):
        return status, (message or b"").decode("utf-8", "replace")

    def initialization_calls(self, start_time):
        return [("enterInitializationMode", self.fmu.enterInitializationMode,
                 (None, start_time))]

    def float_call(self, function):
        fn = self.bare(function)
        if fn is None:
            return None

        def call(component, vrs, n, values):    # nValueReferences, then nValues
            return fn(component, vrs, n, values, n)
        return call

    def step_call(self):
        do_step = self.fmu._functions["fmi3DoStep"]
        event, terminate, early, last = c_bool(), c_bool(), c_bool(), c_double()
        outs = (byref(event), byref(terminate), byref(early), byref(last))

        def step(component, t, h, no_set_state_prior):
            status = do_step(component, t, h, no_set_state_prior, *outs)
            # the FMU asks to end the simulation: the run cannot go on (as a discard)
            return DISCARD if terminate.value and status < DISCARD else status
        return step


#: The kind of each version's type name (both versions' names).
_KINDS = {name: kind for cls in (Slave2, Slave3) for kind, name in cls.TYPE_NAMES.items()}


def open_slave(model_description, unzip_dir: str, instance_name: str,
               log: Callable[[str], None]) -> Slave:
    """The slave of the FMU version ``model_description`` declares (ValueError for a
    version this master does not run)."""
    cls = Slave3 if version_of(model_description) == 3 else Slave2
    return cls(model_description, unzip_dir, instance_name, log)
