"""Running a campaign's cases on a Dask cluster: one :class:`~.runner.CaseRunner` per
worker thread and FMU bundle, the FMUs scattered to the workers once."""

from __future__ import annotations

import atexit
import itertools
import multiprocessing.util
import threading
import time
from typing import Callable, Iterable

from .campaign import CaseSpec
from .runner import CaseRunner, one_line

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


def run_dask(address: str, bundle: dict, specs: Iterable[CaseSpec],
             on_row: Callable[[dict], None], client=None) -> None:
    """Run ``specs`` on the Dask cluster whose scheduler is at ``address`` (or on an
    open ``client``); ``on_row`` gets each row as its case finishes.  A few cases per
    worker thread are submitted at a time, the next as one finishes, so that a campaign
    of millions of cases is never held in memory all at once."""
    import hashlib
    from distributed import Client, as_completed
    own = client is None
    if own:
        client = Client(address, timeout="30s")
    bundle_id = hashlib.sha256(b"".join(bundle[k] for k in sorted(bundle))).hexdigest()[:16]
    pending = iter(specs)
    by_key: dict = {}
    try:
        shared = client.scatter(bundle, broadcast=True, hash=False)
        window = max(64, 4 * sum(client.nthreads().values()))
        running = as_completed()

        def submit(spec: CaseSpec) -> None:
            f = client.submit(_dask_case, spec.index, spec.scenario, bundle_id, shared,
                              key=f"rendezvous-case-{bundle_id}-{spec.index}-{time.time_ns()}",
                              pure=False, retries=0)
            by_key[f.key] = (f, spec)
            running.add(f)
        for spec in itertools.islice(pending, window):
            submit(spec)
        for f in running:
            _, spec = by_key.pop(f.key)
            try:
                row = f.result()
            except Exception as exc:   # the task's worker died (KilledWorker) or similar
                row = {"case": spec.index, "scenario": spec.scenario.get("name"),
                       "rendezvous": False, "error": one_line(
                           f"Dask task failed: {type(exc).__name__}: {exc}")}
            on_row(row)
            f.release()
            nxt = next(pending, None)
            if nxt is not None:
                submit(nxt)
    finally:
        for f, _ in by_key.values():
            f.cancel()
        if own:
            client.close()


class DaskExecutor:
    """The executor (:mod:`.executor`) of a Dask cluster: the scheduler at ``address``,
    or an open ``client``."""

    def __init__(self, bundle: dict, address: str | None = None, client=None):
        self.bundle, self.address, self.client = bundle, address, client

    def run(self, specs: Iterable[CaseSpec], on_row: Callable[[dict], None]) -> None:
        run_dask(self.address, self.bundle, specs, on_row, client=self.client)
