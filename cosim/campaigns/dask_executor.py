"""Running a campaign's cases on a Dask cluster: one :class:`~.runner.CaseRunner` per
worker thread and FMU bundle, the FMUs scattered to the workers once."""

from __future__ import annotations

import atexit
import multiprocessing.util
import threading
import time
from typing import Callable

from .campaign import CaseSpec
from .runner import CaseRunner, _one_line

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
