"""One worker's case runner: the FMUs extracted once, one master reused across cases.

Between cases the runner resets the instances (fmi2Reset) and initialises them again
with the next case's parameters, so nothing is rebuilt or re-extracted per case.  It
receives the FMUs as bytes (:func:`fmu_bundle`), so cluster workers need the project
installed but not the FMU files.  A case that fails (invalid scenario, FMU failure) is
a row with its ``error``.
"""

from __future__ import annotations

import os
import shutil
import socket
import tempfile
import time
import traceback
from pathlib import Path

from .. import report, scenario as scenario_mod, system
from ..report import SUMMARY_FIELDS

MAX_ERROR_CHARS = 4000


def fmu_bundle(fmu_dir: Path = system.DEFAULT_FMU_DIR) -> dict[str, bytes]:
    """The FMUs a case needs, as bytes (built first if missing or stale)."""
    names = system.FMU_NAMES + (system.LINK_FMU,)      # cases with a link need Datalink
    system.ensure_fmus(fmu_dir, names)
    return {name: (Path(fmu_dir) / f"{name}.fmu").read_bytes() for name in names}


def _one_line(text: str) -> str:
    text = " | ".join(line.rstrip() for line in str(text).splitlines() if line.strip())
    return text if len(text) <= MAX_ERROR_CHARS else text[:MAX_ERROR_CHARS - 3] + "..."


class CaseRunner:
    """Runs cases in one process: the FMUs extracted once into ``work_dir``, one
    master whose instances are reset between cases.

    ``masters_built`` counts the masters made (one, unless a case failed or the
    communication step changed); ``cases_run`` the cases run."""

    def __init__(self, bundle: dict[str, bytes], work_dir: str | Path | None = None):
        from fmpy import extract
        self._own_dir = work_dir is None
        self.dir = Path(work_dir or tempfile.mkdtemp(prefix="rendezvous-sweep-"))
        self.dir.mkdir(parents=True, exist_ok=True)
        self.extracted = {}
        for name, data in bundle.items():
            f = self.dir / f"{name}.fmu"
            f.write_bytes(data)
            self.extracted[str(f.resolve())] = extract(str(f), unzipdir=str(self.dir / name))
        self.master = None
        self.masters_built = 0
        self.cases_run = 0
        self.worker = f"{socket.gethostname()}:{os.getpid()}"

    def _master_for(self, case):
        from ..master import Master
        comps = system.components(case, self.dir)
        if self.master is not None and self.master.step == case.step \
                and [c.name for c in self.master.components] == [c.name for c in comps]:
            self.master.reset({c.name: c.parameters for c in comps})
            return self.master
        self.close_master()
        self.master = Master(comps, system.connections(case), step=case.step,
                             extracted=self.extracted)
        self.masters_built += 1
        return self.master

    def close_master(self) -> None:
        if self.master is not None:
            try:
                self.master.close()
            finally:
                self.master = None

    def run(self, index: int, scenario: dict) -> dict:
        """Run one case; returns its summary fields (``error`` set if it failed)."""
        wall0, cpu0 = time.perf_counter(), time.process_time()
        self.cases_run += 1
        row = dict.fromkeys(SUMMARY_FIELDS)
        row.update(case=index, scenario=scenario.get("name"), rendezvous=False,
                   worker=self.worker)

        def finish(**kw):
            row.update(kw)
            if row["error"] is not None:
                row["error"] = _one_line(row["error"])
            if row["wall_time_s"] is None:
                row["wall_time_s"] = time.perf_counter() - wall0
            row["cpu_time_s"] = time.process_time() - cpu0
            return row

        try:
            sc = scenario_mod.parse(scenario)
        except scenario_mod.ScenarioError as exc:
            return finish(error=f"invalid scenario: {exc}")
        row["plant"] = sc.plant
        if sc.plant != "point-mass":
            return finish(error=f"simulation.plant = {sc.plant!r}: only 'point-mass' is "
                                f"available in this version")
        try:
            master = self._master_for(sc.case)
            result = system.run(sc.case, master, record_every=1 << 40)
        except Exception as exc:
            self.close_master()
            return finish(error=f"{type(exc).__name__}: {exc} "
                                f"({traceback.format_exc(limit=-1).strip().splitlines()[-2:]})")
        if result.error:
            self.close_master()   # never reuse instances that failed
        summary = report.result_summary(sc.case.name, sc.plant, result)
        return finish(**summary)

    def close(self) -> None:
        self.close_master()
        if self._own_dir:
            shutil.rmtree(self.dir, ignore_errors=True)
