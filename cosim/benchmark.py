"""The figures ``rendezvous bench`` prints: speed of the in-process engine, of the FMUs
under the fmpy master, of the 6-DOF plant through the FMUs and of a whole
``rendezvous run`` command, each with the machine's load beside it.

The machine may be shared, so every figure is measured as CPU time of this process
(``time.process_time``: what the run itself cost, whatever else runs) and as wall time
(what a user waits), and the engines run interleaved, ``repeats`` times each; the best
and the median are printed.  docs/benchmarks.md holds the figures measured this way.

Every run goes through the Python API (:func:`cosim.api.simulate`), as ``rendezvous
run`` does.  A case with an own aircraft FMU (``[receiver.fmu]``, ``[tanker.fmu]``)
is timed through the FMUs only: the in-process engine flies the project's own models
and cannot fly it, so the in-process figure, the FMI cost, the results comparison and
the 6-DOF figures (the project's plant) are left out with a note saying why.
"""

from __future__ import annotations

import dataclasses
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import api
from .case import Case

def load_text() -> str:
    """The load average (1, 5, 15 min) and the number of cores, for the printout."""
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:     # pragma: no cover - not on this platform
        return "load average unknown"
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f} ({os.cpu_count()} cores)"


@dataclass
class Timing:
    """Repeated timings of one engine on one case."""

    steps: int = 0
    sim_time: float = 0.0
    cpu: list = field(default_factory=list)     #: s per run, this process's CPU
    wall: list = field(default_factory=list)    #: s per run, the run's own wall time

    def us_per_step(self, which: str = "cpu", how=min) -> float:
        return 1e6 * how(getattr(self, which)) / self.steps

    def real_time_factor(self, which: str = "cpu", how=min) -> float:
        return self.sim_time / how(getattr(self, which))


def _timed(run):
    c0 = time.process_time()
    result = run()
    return result, time.process_time() - c0


def in_process_note(case: Case) -> str | None:
    """Why ``case`` cannot be timed in-process (it has an own aircraft FMU), or None."""
    own = api.own_fmus(case)
    if not own:
        return None
    return (f"not measured: '{own[0]}' is an own FMU, which only the FMU path flies "
            f"(the in-process engine flies the project's own models)")


def measure_engines(case: Case, fmu_dir: Path, repeats: int = 3, fmi_version: int = 2):
    """(in-process Timing, FMU Timing, results identical) of ``case``, the two engines
    interleaved ``repeats`` times; with an own aircraft FMU (:func:`in_process_note`)
    only the FMU path: (None, FMU Timing, None).  Raises RuntimeError if a run fails.
    The FMUs in ``fmu_dir`` (their FMI ``fmi_version`` builds) must be built."""
    fmi = Timing()
    ref = Timing() if in_process_note(case) is None else None
    identical = True if ref is not None else None
    engines = [(fmi, lambda: api.simulate(case, "fmi", fmu_dir=fmu_dir, build=False,
                                          fmi_version=fmi_version))]
    if ref is not None:
        engines.insert(0, (ref, lambda: api.simulate(case, "reference")))
    for _ in range(repeats):
        for timing, run in engines:
            result, cpu = _timed(run)
            if result.error:
                raise RuntimeError(result.error)
            timing.steps, timing.sim_time = result.steps, result.sim_time
            timing.cpu.append(cpu)
            timing.wall.append(result.wall_time)
            if timing is ref:
                ref_columns = result.columns
            else:
                identical = identical and result.columns == ref_columns
    return ref, fmi, identical if ref is not None else None


def measure_sixdof(case: Case, fmu_dir: Path, fmi_version: int = 2):
    """(through the FMUs, in-process) Timings of ``case`` with the 6-DOF plant, once each."""
    six = dataclasses.replace(case, plant="jsbsim")
    out = []
    for run in (lambda: api.simulate(six, "fmi", fmu_dir=fmu_dir, build=False,
                                     fmi_version=fmi_version),
                lambda: api.simulate(six, "reference")):
        result, cpu = _timed(run)
        if result.error:
            raise RuntimeError(result.error)
        out.append(Timing(result.steps, result.sim_time, [cpu], [result.wall_time]))
    return tuple(out)


def measure_command(scenario: str, fmu_dir: Path, repeats: int = 1,
                    fmi_version: int = 2) -> tuple[list, list]:
    """(wall s, CPU s) of each of ``repeats`` runs of the whole ``rendezvous run SCENARIO
    --quiet`` command in a fresh interpreter (start, build check, run, results.csv,
    summary.json, both plots), with the FMUs in ``fmu_dir`` already built."""
    walls, cpus = [], []
    code = "import sys; from cosim.cli import main; sys.argv[0] = 'rendezvous'; main()"
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="rendezvous-bench-") as tmp:
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", code, "run", scenario, "--out",
                                   str(Path(tmp) / "out"), "--fmus", str(fmu_dir), "--quiet",
                                   "--fmi-version", str(fmi_version)],
                                  capture_output=True, text=True)
            walls.append(time.perf_counter() - t0)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            if proc.returncode not in (0, 1):
                raise RuntimeError(f"rendezvous run {scenario} exited {proc.returncode}: "
                                   f"{proc.stderr.strip()[-500:]}")
            cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return walls, cpus


def engine_lines(ref: Timing | None, fmi: Timing, identical: bool | None, instances: int,
                 note: str | None = None) -> list[str]:
    """The printed lines of :func:`measure_engines`' figures; without the in-process
    timing (``ref`` None) the FMU line and ``note`` (:func:`in_process_note`)."""
    lines = []
    for label, t in (("in-process (no FMI)", ref),
                     (f"FMUs + fmpy master ({instances} instances)", fmi)):
        if t is None:
            lines.append(f"  {label + ':':34s} {note}")
            continue
        us = t.us_per_step()
        lines.append(f"  {label + ':':34s} {us:6.1f} us/step {t.real_time_factor():7.0f}x "
                     f"real time (CPU, best; median {t.us_per_step(how=statistics.median):.1f}"
                     f" us; wall best {t.us_per_step('wall'):.1f} us)")
    if ref is None:
        return lines
    cost = min(fmi.cpu) / min(ref.cpu)
    per_instance = (fmi.us_per_step() - ref.us_per_step()) / instances
    lines.append(f"  {'FMI cost:':34s} {cost:6.2f}x the in-process CPU time "
                 f"({per_instance:.1f} us per FMU instance per step)")
    lines.append(f"  {'results identical:':34s} {'yes' if identical else 'NO'} "
                 f"(every recorded series, FMUs against in-process)")
    return lines


def sixdof_lines(fmu: Timing, inproc: Timing) -> list[str]:
    rtf = fmu.real_time_factor()
    return [f"  {'6-DOF through the FMUs:':34s} {rtf:7.1f}x real time (CPU; wall "
            f"{fmu.real_time_factor('wall'):.1f}x; {fmu.us_per_step():.0f} us/step)",
            f"  {'6-DOF in-process (JSBSim floor):':34s} {inproc.real_time_factor():7.1f}x "
            f"real time (CPU; {inproc.us_per_step():.0f} us/step)"]


def command_lines(scenario: str, walls: list, cpus: list) -> list[str]:
    median = (f", median {statistics.median(walls):.2f} s" if len(walls) > 1 else "")
    return [f"  {f'rendezvous run {scenario} (whole):':34s} wall {min(walls):6.2f} s, CPU "
            f"{min(cpus):.2f} s (best of {len(walls)}{median}; FMUs built)"]
