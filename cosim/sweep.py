"""Running a campaign's cases: a local pool of worker processes, or a Dask cluster.

Each worker process extracts the FMUs once and keeps one master (six FMU instances)
for all its cases: between cases it resets the instances (fmi2Reset) and initialises
them again with the next case's parameters, so nothing is rebuilt or re-extracted per
case.  A worker receives the FMUs as bytes, so cluster workers need the project
installed but not the FMU files.

Every finished case is one row of ``DIR/cases.csv``, appended and flushed as it
arrives; a campaign started again on the same folder runs only the cases without a
row.  A case that fails (invalid scenario, FMU failure, worker process death) is a
row with its ``error``.
"""

from __future__ import annotations

import atexit
import collections
import csv
import io
import json
import multiprocessing
import multiprocessing.connection
import multiprocessing.util
import os
import shutil
import signal
import socket
import tempfile
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from . import report, scenario as scenario_mod, system
from .campaign import Campaign, CampaignError, CaseSpec

#: the summary fields of ``rendezvous run`` (summary.json), in its order
SUMMARY_FIELDS = ("scenario", "plant", "rendezvous", "time_s", "sim_time_s",
                  "final_distance_ft", "final_heading_error_deg", "final_airspeed_error_fps",
                  "min_distance_ft", "steps", "wall_time_s", "real_time_factor", "error")
#: receiver start relative to the tanker's start, for the map
START_FIELDS = ("start_north_of_tanker_ft", "start_east_of_tanker_ft")
#: how each case ran: CPU seconds the case took in its worker, and which worker
RUN_FIELDS = ("cpu_time_s", "worker")
#: fields that differ from one run of the same case to the next
TIMING_FIELDS = ("wall_time_s", "real_time_factor", "cpu_time_s", "worker")
MAX_ERROR_CHARS = 4000


def columns(campaign: Campaign) -> list[str]:
    """cases.csv header: case index, the varied keys, start, summary, run fields."""
    return ["case", *campaign.keys, *START_FIELDS, *SUMMARY_FIELDS, *RUN_FIELDS]


def fmu_bundle(fmu_dir: Path = system.DEFAULT_FMU_DIR) -> dict[str, bytes]:
    """The FMUs a case needs, as bytes (built first if missing or stale)."""
    system.ensure_fmus(fmu_dir)
    return {name: (Path(fmu_dir) / f"{name}.fmu").read_bytes() for name in system.FMU_NAMES}


def _one_line(text: str) -> str:
    text = " | ".join(line.rstrip() for line in str(text).splitlines() if line.strip())
    return text if len(text) <= MAX_ERROR_CHARS else text[:MAX_ERROR_CHARS - 3] + "..."


# --- one worker process --------------------------------------------------------------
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
        from .master import Master
        comps = system.components(case, self.dir)
        if self.master is not None and self.master.step == case.step:
            self.master.reset({c.name: c.parameters for c in comps})
            return self.master
        self.close_master()
        self.master = Master(comps, system.connections(), step=case.step,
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
        summary = report.summary_dict(sc.case.name, sc.plant, result.rendezvous, result.time,
                                      result.sim_time, result.final, result.steps,
                                      result.wall_time, result.error)
        return finish(**summary)

    def close(self) -> None:
        self.close_master()
        if self._own_dir:
            shutil.rmtree(self.dir, ignore_errors=True)


def _worker_main(conn, bundle: dict, work_dir: str) -> None:
    """A local pool worker: run (index, scenario) messages until None or EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent handles Ctrl-C
    try:
        runner = CaseRunner(bundle, work_dir)
    except Exception as exc:
        conn.send(("failed", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", runner.worker))
    try:
        while True:
            try:
                msg = conn.recv()
            except EOFError:
                break
            if msg is None:
                break
            conn.send(runner.run(*msg))
    finally:
        runner.close()
        shutil.rmtree(work_dir, ignore_errors=True)   # also when the parent was killed
        try:
            Path(work_dir).parent.rmdir()   # the pool's folder, once no worker uses it
        except OSError:
            pass


class WorkerStartError(RuntimeError):
    """A worker process could not start (extract the FMUs, import the project)."""


# --- local pool ------------------------------------------------------------------------
@dataclass
class _Worker:
    proc: multiprocessing.Process
    conn: multiprocessing.connection.Connection
    work_dir: Path
    spec: CaseSpec | None = None


class LocalPool:
    """``workers`` processes (spawned), each a :class:`CaseRunner` reused across cases.

    A worker that dies takes only its current case with it: that case becomes a row
    with the error, and a fresh worker takes its place."""

    def __init__(self, bundle: dict[str, bytes], workers: int):
        self.bundle = bundle
        self.n = max(1, int(workers))
        self._ctx = multiprocessing.get_context("spawn")
        self._root = Path(tempfile.mkdtemp(prefix="rendezvous-sweep-"))
        self._count = 0
        self.workers: list[_Worker] = []

    def _start(self) -> _Worker:
        parent, child = self._ctx.Pipe()
        self._count += 1
        work_dir = self._root / f"w{self._count}"
        proc = self._ctx.Process(target=_worker_main, daemon=True,
                                 args=(child, self.bundle, str(work_dir)),
                                 name=f"rendezvous-sweep-worker-{self._count}")
        proc.start()
        child.close()
        return _Worker(proc, parent, work_dir)

    @staticmethod
    def _ready(w: _Worker) -> _Worker:
        """Wait until ``w`` has extracted the FMUs; a worker that cannot start is a
        broken installation, not a failed case."""
        try:
            kind, detail = w.conn.recv()
        except (EOFError, OSError):
            w.proc.join()
            kind, detail = "failed", f"exit code {w.proc.exitcode}"
        if kind != "ready":
            raise WorkerStartError(f"a sweep worker process could not start: {detail}")
        return w

    def run(self, specs: Iterable[CaseSpec], on_row: Callable[[dict], None]) -> None:
        pending = collections.deque(specs)
        try:
            self.workers = [self._start() for _ in range(min(self.n, len(pending)))]
            for w in self.workers:
                self._ready(w)
            while True:
                for w in self.workers:
                    if w.spec is None and pending:
                        if not w.proc.is_alive():   # died between cases
                            self._replace(w)
                        spec = pending.popleft()
                        try:
                            w.conn.send((spec.index, spec.scenario))
                        except OSError:             # died just now: the case never ran
                            pending.appendleft(spec)
                            self._replace(w)
                            continue
                        w.spec = spec
                busy = [w for w in self.workers if w.spec is not None]
                if not busy:
                    break
                ready = multiprocessing.connection.wait(
                    [w.conn for w in busy] + [w.proc.sentinel for w in busy])
                for w in busy:
                    if w.conn in ready or w.proc.sentinel in ready:
                        self._collect(w, on_row)
        finally:
            self.close()

    def _collect(self, w: _Worker, on_row) -> None:
        row = None
        try:
            if w.conn.poll():
                row = w.conn.recv()
        except (EOFError, OSError):
            row = None
        if row is not None:
            w.spec = None
            on_row(row)
            return
        if w.proc.is_alive():
            return
        spec = w.spec
        w.proc.join()
        on_row({"case": spec.index, "scenario": spec.scenario.get("name"),
                "rendezvous": False,
                "error": f"worker process died (exit code {w.proc.exitcode}) while "
                         f"running this case"})
        self._replace(w)

    def _replace(self, w: _Worker) -> None:
        """A fresh process in place of the dead worker ``w``."""
        w.proc.join()
        w.conn.close()
        shutil.rmtree(w.work_dir, ignore_errors=True)
        fresh = self._ready(self._start())
        w.proc, w.conn, w.work_dir, w.spec = fresh.proc, fresh.conn, fresh.work_dir, None

    def close(self) -> None:
        for w in self.workers:
            try:
                if w.proc.is_alive() and w.spec is None:
                    w.conn.send(None)
            except OSError:
                pass
        for w in self.workers:
            w.proc.join(timeout=5 if w.spec is None else 0)
            if w.proc.is_alive():
                w.proc.terminate()
                w.proc.join()
            w.conn.close()
        self.workers = []
        shutil.rmtree(self._root, ignore_errors=True)


# --- Dask -----------------------------------------------------------------------------
_RUNNERS = threading.local()
_ALL_RUNNERS: list[CaseRunner] = []


def _close_runners() -> None:
    while _ALL_RUNNERS:
        _ALL_RUNNERS.pop().close()


def _dask_case(index: int, scenario: dict, bundle_id: str, bundle: dict) -> dict:
    """A Dask task: one case on this worker thread's CaseRunner (made once per
    thread and FMU bundle, closed at process exit)."""
    runners = getattr(_RUNNERS, "by_bundle", None)
    if runners is None:
        runners = _RUNNERS.by_bundle = {}
    runner = runners.get(bundle_id)
    if runner is None:
        if not _ALL_RUNNERS:
            atexit.register(_close_runners)
            multiprocessing.util.Finalize(None, _close_runners, exitpriority=10)
        runner = runners[bundle_id] = CaseRunner(bundle)
        _ALL_RUNNERS.append(runner)
    return runner.run(index, scenario)


def run_dask(address: str, bundle: dict, specs: list[CaseSpec],
             on_row: Callable[[dict], None], client=None) -> None:
    """Run ``specs`` on the Dask cluster whose scheduler is at ``address`` (or on an
    open ``client``); ``on_row`` gets each row as its case finishes."""
    import hashlib
    from distributed import Client, as_completed
    own = client is None
    if own:
        client = Client(address, timeout="30s")
    bundle_id = hashlib.sha256(b"".join(bundle[k] for k in sorted(bundle))).hexdigest()[:16]
    futures = []
    try:
        shared = client.scatter(bundle, broadcast=True, hash=False)
        by_key = {}
        for spec in specs:
            f = client.submit(_dask_case, spec.index, spec.scenario, bundle_id, shared,
                              key=f"rendezvous-case-{bundle_id}-{spec.index}-{time.time_ns()}",
                              pure=False, retries=0)
            futures.append(f)
            by_key[f.key] = spec
        for f in as_completed(futures):
            spec = by_key[f.key]
            try:
                row = f.result()
            except Exception as exc:   # the task's worker died (KilledWorker) or similar
                row = {"case": spec.index, "scenario": spec.scenario.get("name"),
                       "rendezvous": False, "error": _one_line(
                           f"Dask task failed: {type(exc).__name__}: {exc}")}
            on_row(row)
            f.release()
    finally:
        for f in futures:
            f.cancel()
        if own:
            client.close()


# --- cases.csv ------------------------------------------------------------------------
def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def parse_cell(text: str):
    """A cases.csv cell back to a value: '' -> None, true/false, int, float, str."""
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


class CasesFile:
    """``cases.csv``: one line per finished case, appended and flushed at once."""

    def __init__(self, path: Path, header: list[str]):
        self.path = Path(path)
        self.header = header

    def read(self) -> dict[int, dict]:
        """Rows by case index.  A torn last line (the process was killed while
        writing it) is dropped from the file; so is a line of the wrong width."""
        if not self.path.exists():
            return {}
        text = self.path.read_text()
        if text and not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]
        lines = text.splitlines(keepends=True)
        if not lines:
            return {}
        header = next(csv.reader([lines[0]]))
        if header != self.header:
            raise CampaignError(
                f"{self.path} has other columns than this campaign's; use another --out "
                f"(its columns: {', '.join(header)})")
        rows, keep = {}, [lines[0]]
        for line in lines[1:]:
            cells = next(csv.reader([line]), [])
            if len(cells) != len(header):
                continue
            row = {k: parse_cell(c) for k, c in zip(header, cells)}
            if not isinstance(row["case"], int):
                continue
            rows[row["case"]] = row
            keep.append(line)
        if "".join(keep) != self.path.read_text():
            self.path.write_text("".join(keep))
        return rows

    def open(self):
        new = not self.path.exists() or self.path.stat().st_size == 0
        fh = open(self.path, "a", newline="")
        if new:
            fh.write(self._line(self.header))
            fh.flush()
        return fh

    def _line(self, cells) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(cells)
        return buf.getvalue()

    def append(self, fh, row: dict) -> None:
        fh.write(self._line([_cell(row.get(k)) for k in self.header]))
        fh.flush()
        os.fsync(fh.fileno())


# --- a campaign ----------------------------------------------------------------------
@dataclass
class SweepOutcome:
    rows: dict[int, dict]     #: every row in cases.csv, by case index
    ran: int                  #: cases run this time
    skipped: int              #: cases found done in cases.csv
    interrupted: bool
    wall_time: float


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:   # pragma: no cover - not Linux
        return os.cpu_count() or 1


def sweep(campaign: Campaign, out_dir: Path, workers: int | None = None,
          scheduler: str | None = None, fmu_dir: Path = system.DEFAULT_FMU_DIR,
          progress: bool = True, max_cases: int | None = None, client=None) -> SweepOutcome:
    """Run the cases of ``campaign`` that ``out_dir/cases.csv`` lacks.

    ``scheduler`` (a Dask address) or ``client`` runs them on a Dask cluster; else a
    local pool of ``workers`` processes (default one per core).  ``max_cases`` runs at
    most that many of the missing cases."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    header = columns(campaign)
    lock = _lock(out_dir)
    try:
        return _sweep(campaign, out_dir, header, workers, scheduler, fmu_dir, progress,
                      max_cases, client)
    finally:
        lock.close()


def _lock(out_dir: Path):
    """An exclusive lock on ``out_dir``: two sweeps on one folder would run cases twice."""
    import fcntl
    fh = open(out_dir / ".sweep.lock", "w")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        raise CampaignError(f"another sweep is running on {out_dir}; wait for it or use "
                            f"another --out") from None
    return fh


def _sweep(campaign, out_dir, header, workers, scheduler, fmu_dir, progress, max_cases,
           client) -> SweepOutcome:
    meta_path = out_dir / "campaign.json"
    meta = {"campaign": campaign.name, "source": str(campaign.source or ""),
            "fingerprint": campaign.fingerprint(), "cases": campaign.n_cases,
            "columns": header}
    if meta_path.exists():
        old = json.loads(meta_path.read_text())
        if old.get("fingerprint") != meta["fingerprint"]:
            raise CampaignError(
                f"{out_dir} holds the cases of another campaign ('{old.get('campaign')}', "
                f"other base, seed, [set] or [vary]); use another --out")
    store = CasesFile(out_dir / "cases.csv", header)
    rows = store.read()
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    specs = [campaign.case(i) for i in range(campaign.n_cases) if i not in rows]
    skipped = campaign.n_cases - len(specs)
    if max_cases is not None:
        specs = specs[:max(0, max_cases)]
    by_index = {s.index: s for s in specs}
    t0 = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=campaign.n_cases, initial=skipped, unit="case", dynamic_ncols=True,
                   smoothing=0.05, desc=campaign.name)
    counts = {"ok": sum(1 for r in rows.values() if r.get("rendezvous") is True),
              "done": len(rows)}

    def postfix():
        if bar is not None:
            failed = counts["done"] - counts["ok"]
            bar.set_postfix_str(f"rendezvous {counts['ok']}/{counts['done']}, "
                                f"failed {failed}", refresh=False)
    postfix()
    interrupted = False
    ran = 0
    fh = store.open()
    try:
        def on_row(result: dict) -> None:
            nonlocal ran
            spec = by_index[result["case"]]
            row = dict(result)
            row.update(spec.inputs)
            row["start_north_of_tanker_ft"] = spec.start_north_ft
            row["start_east_of_tanker_ft"] = spec.start_east_ft
            store.append(fh, row)
            rows[spec.index] = {k: parse_cell(_cell(row.get(k))) for k in header}
            ran += 1
            counts["done"] += 1
            counts["ok"] += bool(row.get("rendezvous"))
            if bar is not None:
                postfix()
                bar.update(1)

        if specs:
            bundle = fmu_bundle(fmu_dir)
            if scheduler is not None or client is not None:
                run_dask(scheduler, bundle, specs, on_row, client=client)
            else:
                LocalPool(bundle, workers or default_workers()).run(specs, on_row)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        fh.close()
        if bar is not None:
            bar.close()
    return SweepOutcome(rows, ran, skipped, interrupted, time.perf_counter() - t0)
