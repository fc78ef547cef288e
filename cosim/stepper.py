"""The master's step loop: one interface, two implementations, chosen once per run.

A :class:`StepLoop` does a run's communication steps over one flat vector of the
instances' outputs: :meth:`~StepLoop.advance` takes the system from t to t + h (each
instance's connected inputs set, its step done, its outputs read), then
:meth:`~StepLoop.watched` gives the values a stop condition looks at and
:meth:`~StepLoop.snapshot` records a row; :func:`cosim.master.drive` calls them.

- :class:`CLoop`: one ctypes call a step into the project's C library
  (:mod:`cosim.stepper_library`, ``native/stepper.c``), which makes every fmi2SetReal,
  fmi2DoStep, fmi2GetReal, fmi2GetInteger and fmi2GetBoolean of the step (their FMI 3.0
  counterparts for an FMI 3.0 instance) through the FMUs' own function pointers.
- :class:`PythonLoop`: the same FMI calls with the same values in the same order, one
  by one from Python (same results, bit for bit; the same failure when a call fails).

:func:`choose` takes the C loop where it can be had and otherwise the Python loop,
with the reason (``RENDEZVOUS_MASTER_LOOP=python``, no compiler, an instance whose FMI
functions are not those of a loaded library) in :attr:`StepLoop.why`.

The instances are the master's: each gives ``name``, ``functions`` (the names of its
per-step FMI functions), ``native_spec(offset, sources)``
(its handle, FMI function addresses and value references for the C loop, or None),
``writer(pick)``, ``do_step(t, h)``, ``reader(offset)`` and ``check_status(call,
status)`` (raises the master's failure for a status above Warning).
"""

from __future__ import annotations

import abc
import ctypes
import operator
from ctypes import c_double, c_size_t, c_uint, c_void_p
from typing import Callable, Sequence

from . import stepper_library


def call_name(function: str, t: float) -> str:
    """A step's FMI call as a failure names it: fmi2DoStep (fmi3DoStep) with the
    step's start."""
    return f"{function} at t = {t:.6g} s" if function.endswith("DoStep") else function


def picker(indices: Sequence[int]) -> Callable[[list], tuple]:
    """``f(values)``: the tuple of ``values`` at ``indices`` (operator.itemgetter, which
    gives a bare value for one index and needs at least one)."""
    if len(indices) >= 2:
        return operator.itemgetter(*indices)
    if indices:
        i = indices[0]
        return lambda values: (values[i],)
    return lambda values: ()


def nothing(flat) -> None:
    """The write of an instance without connected inputs, the read of one without
    read outputs."""


class StepLoop(abc.ABC):
    """A run's communication steps over the flat output vector.

    ``instances``: per instance in stepping order (definition order for Jacobi
    coupling, the Gauss-Seidel order otherwise) ``(instance, offset, sources)``: the
    instance, the flat index of its first output, the flat index feeding each of its
    connected inputs.  ``record`` and ``watch`` are flat indices; ``watch_names`` the
    names :meth:`watched` gives their values under; :meth:`snapshot` appends
    ``(t, recorded values...)`` to ``rows``."""

    #: "c" or "python"
    kind: str

    def __init__(self, why: str):
        #: why this loop steps the run: where the C library is, or why it is not used
        self.why = why

    @abc.abstractmethod
    def advance(self, t: float, h: float) -> None:
        """One communication step from t to t + h."""

    @abc.abstractmethod
    def watched(self) -> dict:
        """The watched values after the last step, by name."""

    @abc.abstractmethod
    def snapshot(self, t: float) -> None:
        """Append the row of time ``t`` and the recorded values."""

    def close(self) -> None:
        """Free what the loop holds (once; the loop is not used after)."""


class PythonLoop(StepLoop):
    """The FMI calls of each step made one by one from Python."""

    kind = "python"

    def __init__(self, instances: Sequence[tuple], flat: list, gauss_seidel: bool,
                 record: Sequence[int], watch_names: tuple, watch: Sequence[int],
                 rows: list, why: str):
        super().__init__(why)
        #: per instance in stepping order: (write(flat), do_step(t, h), read(flat))
        self._steps = [(inst.writer(picker(sources)) if sources else nothing,
                        inst.do_step, inst.reader(offset))
                       for inst, offset, sources in instances]
        self._flat = flat
        self._jacobi = not gauss_seidel
        self._recorded = picker(record)
        self._watch_names = watch_names
        self._watched = picker(watch)
        self._rows = rows

    def advance(self, t: float, h: float) -> None:
        steps, flat = self._steps, self._flat
        if self._jacobi:        # every input from the outputs of the same instant
            for step in steps:
                step[0](flat)
            for step in steps:
                step[1](t, h)
            for step in steps:
                step[2](flat)
        else:                   # each instance sees the outputs of those stepped before
            for write, do_step, read in steps:
                write(flat)
                do_step(t, h)
                read(flat)

    def watched(self) -> dict:
        return dict(zip(self._watch_names, self._watched(self._flat)))

    def snapshot(self, t: float) -> None:
        self._rows.append((t,) + self._recorded(self._flat))


def _array(ctype, values):
    values = list(values)
    return (ctype * max(1, len(values)))(*values)


class CLoop(StepLoop):
    """One ctypes call a communication step into the C library (``lib``).

    ``specs`` holds, per instance in stepping order, what its ``native_spec`` gives:
    ``(fmi, component, functions, offset, vr_write, sources, vr_real, vr_int,
    vr_bool)``, its FMI version (2 or 3), the instance handle, the addresses of its
    ``functions`` (:attr:`cosim.slave.Slave.FUNCTIONS`: set the Float inputs, do the
    step, get the Float, Integer and Boolean outputs), the flat index of its first output, the
    value references of its written inputs with the flat index feeding each, and
    those of its Real, Integer and Boolean outputs.  The library gathers the recorded
    and the watched values after every step.  Raises RuntimeError if the library
    refuses the plan."""

    kind = "c"

    def __init__(self, lib: ctypes.CDLL, instances: Sequence, specs: Sequence[tuple],
                 flat: list, gauss_seidel: bool, record: Sequence[int], watch_names: tuple,
                 watch: Sequence[int], rows: list, why: str):
        super().__init__(why)
        self._lib = lib
        pick = list(record) + list(watch)
        handle = lib.rfmi_stepper_new(len(specs), len(flat), int(gauss_seidel), len(pick),
                                      _array(c_size_t, pick))
        if not handle:
            raise RuntimeError("rfmi_stepper_new refused the run's plan")
        self._handle = c_void_p(handle)
        try:
            for k, (fmi, comp, fns, offset, vr_write, sources, vr_real, vr_int, vr_bool) in \
                    enumerate(specs):
                rc = lib.rfmi_stepper_instance(
                    self._handle, k, fmi, comp, _array(c_void_p, fns), offset,
                    len(vr_write), _array(c_uint, vr_write), _array(c_size_t, sources),
                    len(vr_real), _array(c_uint, vr_real), len(vr_int), _array(c_uint, vr_int),
                    len(vr_bool), _array(c_uint, vr_bool))
                if rc != 0:
                    raise RuntimeError(f"rfmi_stepper_instance refused instance {k}")
            # the flat vector and the picked values: views of the C memory, valid
            # until close; the flat vector starts as the instances' first reads gave it
            n_flat = len(flat)
            flat_c = (c_double * max(1, n_flat)).from_address(
                ctypes.addressof(lib.rfmi_stepper_flat(self._handle).contents))
            flat_c[:n_flat] = flat
            lib.rfmi_stepper_gather(self._handle)
        except BaseException:
            self.close()
            raise
        self._picked = (c_double * max(1, len(pick))).from_address(
            ctypes.addressof(lib.rfmi_stepper_picked(self._handle).contents))
        self._step = lib.rfmi_stepper_step
        self._instances = list(instances)
        self._n_rec = len(record)
        self._n_pick = len(pick)
        self._watch_names = watch_names
        self._rows = rows

    def advance(self, t: float, h: float) -> None:
        status = self._step(self._handle, t, h)
        if status:
            lib = self._lib
            k = lib.rfmi_stepper_failed_instance(self._handle)
            inst = self._instances[k]
            function = inst.functions[lib.rfmi_stepper_failed_call(self._handle) - 1]
            inst.check_status(call_name(function, t), status)

    def watched(self) -> dict:
        return dict(zip(self._watch_names, self._picked[self._n_rec:self._n_pick]))

    def snapshot(self, t: float) -> None:
        self._rows.append((t, *self._picked[:self._n_rec]))

    def close(self) -> None:
        handle, self._handle = getattr(self, "_handle", None), None
        self._picked = None
        if handle is not None and handle.value:
            self._lib.rfmi_stepper_free(handle)


def choose(instances: Sequence[tuple], flat: list, gauss_seidel: bool,
           record: Sequence[int], watch_names: tuple, watch: Sequence[int],
           rows: list) -> StepLoop:
    """The run's step loop (arguments as :class:`StepLoop` describes them): the C loop
    if the library is available and every instance's FMI functions are the bare ones
    of a loaded library, else the Python loop, with the reason."""
    args = (flat, gauss_seidel, record, watch_names, watch, rows)
    lib = stepper_library.library()
    if lib is None:
        why = f"the C loop is not available: {stepper_library.unavailable()}"
        return PythonLoop(instances, *args, why)
    specs = [inst.native_spec(offset, sources) for inst, offset, sources in instances]
    foreign = [inst.name for (inst, _, _), spec in zip(instances, specs) if spec is None]
    if foreign:
        why = (f"instance {foreign[0]}'s FMI functions are not those of a loaded "
               f"library")
        return PythonLoop(instances, *args, why)
    try:
        return CLoop(lib, [inst for inst, _, _ in instances], specs, *args,
                     stepper_library.prepare())
    except RuntimeError as exc:
        return PythonLoop(instances, *args, f"the C loop refused the run: {exc}")
