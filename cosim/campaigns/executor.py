"""Where a campaign's cases run: the executor interface and the choice of one.

An executor takes the case specs one at a time as it has room (an iterator of millions
of cases is fine) and hands each finished case's row to ``on_row``; a case that fails
is a row with its ``error``, never an exception.  Two are shipped: the local pool of
worker processes (:class:`~.pool.LocalPool`) and a Dask cluster
(:class:`~.dask_executor.DaskExecutor`).  Another kind (another cluster scheduler)
is a class with the same ``run`` method, passed to :func:`~.sweep.sweep` as
``executor``; the sweep itself does not change.
"""

from __future__ import annotations

import os
from typing import Callable, Iterable, Protocol

from .campaign import CaseSpec


class Executor(Protocol):
    def run(self, specs: Iterable[CaseSpec], on_row: Callable[[dict], None]) -> None:
        """Run every spec; ``on_row(row)`` as each case finishes."""


#: What makes an executor for one sweep, given the FMUs as bytes (name -> bytes).
ExecutorFactory = Callable[[dict], Executor]


def default_workers() -> int:
    """One local worker per core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:   # pragma: no cover - not Linux
        return os.cpu_count() or 1


def choose(workers: int | None = None, scheduler: str | None = None,
           client=None) -> ExecutorFactory:
    """The shipped executors: a Dask cluster if ``scheduler`` (its address) or an open
    ``client`` is given, else a local pool of ``workers`` processes (default one per
    core)."""
    if scheduler is not None or client is not None:
        from .dask_executor import DaskExecutor
        return lambda bundle: DaskExecutor(bundle, scheduler, client)
    from .pool import LocalPool
    return lambda bundle: LocalPool(bundle, workers or default_workers())
