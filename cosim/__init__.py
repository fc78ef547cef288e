"""The application: a small core and two wings.

Core (the modules here): the generic fmpy master (:mod:`.master`), the rendezvous
system wired from FMUs (:mod:`.system`), scenario files (:mod:`.scenario`), the case
types (:mod:`.case`), own aircraft FMUs (:mod:`.aircraft_fmu`), the in-process
reference engine (:mod:`.reference`), the engine choice (:mod:`.engines`), run outputs
(:mod:`.report`), the figures drawn beside a run (:mod:`.plot_worker`), point mass
against 6-DOF (:mod:`.compare`), the benchmark (:mod:`.benchmark`), the master's step
loop (:mod:`.stepper`; its C library, :mod:`.stepper_library`), Ctrl-C raised only
where it is safe (:mod:`.interrupts`), the Python API (:mod:`.api`) and the ``rendezvous`` command line (:mod:`.cli`,
:mod:`.cli_common`).  docs/contributing.md maps every file.
Wings (subpackages that import the core,
never each other; the core imports them only in :mod:`.cli`, to register their
commands): :mod:`.campaigns` (campaign files and sweeps) and :mod:`.interop` (SSP,
Ecos, container FMU).

The Python API (:mod:`.api`) is re-exported here: ``cosim.run("fig2")``,
``cosim.load(...)``, ``cosim.read_cases(folder)``, ``cosim.simulate(case, engine)``;
see the README."""

import fmus  # noqa: F401,E402  (first: it refuses a Python older than the project's)
from .api import Run, ScenarioError, load, read_cases, run, simulate, to_array, units  # noqa: E402

__all__ = ["Run", "ScenarioError", "load", "read_cases", "run", "simulate", "to_array", "units"]
