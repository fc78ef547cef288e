"""The local pool: worker processes (spawned), each a :class:`~.runner.CaseRunner`
reused across cases; a worker that dies takes only its current case with it."""

from __future__ import annotations

import collections
import itertools
import multiprocessing
import multiprocessing.connection
import os
import shutil
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from fmus import scratch

from .campaign import CaseSpec
from .runner import SCRATCH_PREFIX, CaseRunner


def _worker_main(conn, bundle: dict, work_dir: str, parent_pid: int) -> None:
    """A local pool worker: run (index, scenario) messages until None or EOF.

    When the parent is gone (killed: the pipe breaks, or this process is handed to
    another parent while it runs a case) the worker removes its folder and ends
    quietly."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent handles Ctrl-C
    work = Path(work_dir)
    held = scratch.Folder.join(work.parent)
    if held is None:     # the parent ended before this process started
        return

    def clean() -> None:
        shutil.rmtree(work, ignore_errors=True)
        held.leave()   # the last one out: the pool's folder

    def watch_parent() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.2)
        clean()
        os._exit(0)
    threading.Thread(target=watch_parent, daemon=True, name="parent-watch").start()
    runner = None
    try:
        try:
            runner = CaseRunner(bundle, work)
        except Exception as exc:
            conn.send(("failed", f"{type(exc).__name__}: {exc}"))
            return
        conn.send(("ready", runner.worker))
        while True:
            msg = conn.recv()
            if msg is None:
                break
            conn.send(runner.run(*msg))
    except (EOFError, OSError):   # the parent is gone (BrokenPipeError, reset, EOF)
        pass
    finally:
        if runner is not None:
            runner.close()
        clean()


class WorkerStartError(RuntimeError):
    """A worker process could not start (extract the FMUs, import the project)."""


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
        self._root = None   # the workers' folder (a scratch.Folder), made by run
        self._count = 0
        self.workers: list[_Worker] = []

    def _start(self) -> _Worker:
        parent, child = self._ctx.Pipe()
        self._count += 1
        work_dir = Path(self._root.path) / f"w{self._count}"
        proc = self._ctx.Process(target=_worker_main, daemon=True,
                                 args=(child, self.bundle, str(work_dir), os.getpid()),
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
        """Run ``specs`` (taken one at a time as workers become free: an iterator of
        millions is fine); ``on_row`` gets each case's row as it finishes."""
        pending = iter(specs)
        first = collections.deque(itertools.islice(pending, self.n))   # also put back
        if not first:
            return
        self._root = scratch.Folder(SCRATCH_PREFIX)   # killed sweeps' folders removed first
        try:
            self.workers = [self._start() for _ in range(len(first))]
            for w in self.workers:
                self._ready(w)
            while True:
                for w in self.workers:
                    if w.spec is None:
                        spec = first.popleft() if first else next(pending, None)
                        if spec is None:
                            continue
                        if not w.proc.is_alive():   # died between cases
                            self._replace(w)
                        try:
                            w.conn.send((spec.index, spec.scenario))
                        except OSError:             # died just now: the case never ran
                            first.appendleft(spec)
                            self._replace(w)
                            continue
                        w.spec = spec
                busy = [w for w in self.workers if w.spec is not None]
                if not busy:
                    if first:    # put back after a send failed: hand it out again
                        continue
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
        if self._root is not None:
            self._root.remove()
            self._root = None
