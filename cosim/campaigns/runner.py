"""One worker's case runner: the FMUs extracted once, one master reused across cases.

Between cases the runner resets the instances (fmi2Reset) and initialises them again
with the next case's parameters, so nothing is rebuilt or re-extracted per case.  It
receives the FMUs as bytes (:func:`fmu_bundle`), so cluster workers need the project
installed but not the FMU files; an own aircraft FMU of the cases (``[receiver.fmu]``,
``[tanker.fmu]``) travels in the bundle too, under its path (:data:`OWN_FMU_PREFIX`),
and each case flies the worker's copy of it.  A case that fails (invalid scenario, FMU
failure) is a row with its ``error``.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from pathlib import Path

from fmus import scratch

from .. import report, scenario as scenario_mod, system
from ..report import SUMMARY_FIELDS

MAX_ERROR_CHARS = 4000
#: Bundle key of an own aircraft FMU: this prefix and the file's absolute path, as the
#: cases' ``fmu.file`` names it (see :func:`cosim.campaigns.campaign.Campaign.case`).
OWN_FMU_PREFIX = "file:"
#: Bundle key of the FMI version of the bundle's FMUs (b"2" or b"3"; absent: 2).
FMI_VERSION_KEY = "fmi-version"
#: Name prefix of a sweep's temporary folders (the FMUs extracted for its workers)
SCRATCH_PREFIX = "rendezvous-sweep-"


def own_fmu_files(scenario: dict) -> list[str]:
    """The ``fmu.file`` of a case's own aircraft FMUs (``[receiver.fmu]``,
    ``[tanker.fmu]``) that exist, as written in the case's scenario dict."""
    out = []
    for who in ("receiver", "tanker"):
        sec = scenario.get(who)
        table = sec.get("fmu") if isinstance(sec, dict) else None
        file = table.get("file") if isinstance(table, dict) else None
        if isinstance(file, str) and Path(file).is_file() and file not in out:
            out.append(file)
    return out


def fmu_bundle(fmu_dir: Path = system.DEFAULT_FMU_DIR, own=(), fmi: int = 2) -> dict[str, bytes]:
    """The FMI ``fmi`` builds of the FMUs a case needs, as bytes, by FMU name (built
    first if missing or stale; :class:`cosim.system.MissingFmu` if one still is not
    there); ``own``: the files of own aircraft FMUs (:func:`own_fmu_files`) to ship as
    well."""
    names = system.FMU_NAMES + (system.LINK_FMU,)      # cases with a link need Datalink
    system.ensure_fmus(fmu_dir, names, fmi=fmi)
    system.check_fmus(fmu_dir, names, fmi)
    bundle = {name: system.fmu_file(fmu_dir, name, fmi).read_bytes() for name in names}
    bundle[FMI_VERSION_KEY] = str(fmi).encode()
    bundle.update({OWN_FMU_PREFIX + str(f): Path(f).read_bytes() for f in own})
    return bundle


def one_line(text: str) -> str:
    """``text`` as one line of cases.csv: its lines joined, cut to MAX_ERROR_CHARS."""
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
        self._hold = None
        if work_dir is None:   # a folder of its own, removed when this process is gone
            self._hold = scratch.Folder(SCRATCH_PREFIX)
            self.dir = Path(self._hold.path)
        else:
            self.dir = Path(work_dir)
            self.dir.mkdir(parents=True, exist_ok=True)
        self.extracted = {}
        self.own = {}      # an own FMU's path in the cases -> this worker's copy
        #: the FMI version of the bundle's FMUs
        self.fmi = int(bundle.get(FMI_VERSION_KEY, b"2"))
        for k, (name, data) in enumerate(bundle.items()):
            if name == FMI_VERSION_KEY:
                continue
            if name.startswith(OWN_FMU_PREFIX):
                path = name.removeprefix(OWN_FMU_PREFIX)
                # its own name kept: the port map's errors name the file
                f = self.dir / "own" / str(k) / Path(path).name
                f.parent.mkdir(parents=True, exist_ok=True)
                self.own[path] = str(f.resolve())
                name = f"own_{k}"
            else:
                f = system.fmu_file(self.dir, name, self.fmi)
            f.write_bytes(data)
            self.extracted[str(f.resolve())] = extract(str(f), unzipdir=str(self.dir / name))
        self.master = None
        self.masters_built = 0
        self.cases_run = 0
        self.worker = f"{socket.gethostname()}:{os.getpid()}"

    def _master_for(self, case):
        from ..master import Master
        comps = system.components(case, self.dir, fmi=self.fmi)
        same_fmus = self.master is not None and \
            [(c.name, str(c.fmu)) for c in self.master.components] == \
            [(c.name, str(c.fmu)) for c in comps]
        if same_fmus and self.master.step == case.step:
            self.master.reset({c.name: c.parameters for c in comps})
            return self.master
        self.close_master()
        self.master = Master(comps, system.connections(case), step=case.step,
                             extracted=self.extracted)
        self.masters_built += 1
        return self.master

    def _local_fmus(self, scenario: dict) -> dict:
        """``scenario`` with each shipped own FMU's ``fmu.file`` this worker's copy."""
        out = scenario
        for who in ("receiver", "tanker"):
            sec = scenario.get(who)
            table = sec.get("fmu") if isinstance(sec, dict) else None
            if isinstance(table, dict) and table.get("file") in self.own:
                if out is scenario:
                    out = dict(scenario)
                out[who] = dict(sec, fmu=dict(table, file=self.own[table["file"]]))
        return out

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
                row["error"] = one_line(row["error"])
            if row["wall_time_s"] is None:
                row["wall_time_s"] = time.perf_counter() - wall0
            row["cpu_time_s"] = time.process_time() - cpu0
            return row

        try:
            sc = scenario_mod.parse(self._local_fmus(scenario))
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
            self._hold.remove()
