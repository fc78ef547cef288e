"""The two engines that fly a case, chosen by name: ``fmi`` (the FMUs under the fmpy
master, :mod:`cosim.system`) and ``reference`` (the same models in-process, no FMI,
:mod:`cosim.reference`)."""

from __future__ import annotations

from pathlib import Path

from .case import Case, Result

ENGINES = ("fmi", "reference")


def simulate_with(case: Case, engine: str = "fmi", fmu_dir: Path = Path("fmus"), order=None,
             progress=None, on_master=None, build: bool = True,
             record_every: int = 1, fmi: int = 2) -> Result:
    """Fly ``case`` on ``engine``.  For ``fmi``: the FMI ``fmi`` (2 or 3) builds of the
    FMUs in ``fmu_dir`` (built first if ``build`` and any is missing or stale),
    Gauss-Seidel in ``order`` if given, and
    ``on_master(master)`` called as soon as the master exists (its series survive a
    Ctrl-C).  ``progress(t, range_m)`` about once per simulated second; the series
    keep every ``record_every``-th communication point."""
    if engine == "reference":
        from .reference import simulate_in_process
        return simulate_in_process(case, progress=progress, record_every=record_every)
    if engine != "fmi":
        raise ValueError(f"engine = {engine!r}; allowed: {', '.join(map(repr, ENGINES))}")
    from . import system
    if build:
        system.ensure_fmus(fmu_dir, system.fmu_names(case), fmi=fmi)
    master = system.build_master(case, fmu_dir, order=order, fmi=fmi)
    if on_master is not None:
        on_master(master)
    with master:
        return system.run(case, master, progress=progress, record_every=record_every)
