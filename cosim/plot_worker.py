"""The figures of ``rendezvous run`` drawn in a second process, beside the run.

Importing matplotlib costs about 0.6 s of CPU and drawing the two figures of a Fig. 2
run about 0.45 s; in the command's own process both came after the run, one after the
other.  :func:`start` forks a worker as the command begins: it imports matplotlib
while the run runs (on the machine's other core), then waits for the one job,
:meth:`Worker.draw`: the recorded series the figures need (:data:`report.PLOTTED`),
which it draws with :func:`report.plot_trajectory` and :func:`report.plot_controls`
while the command writes results.csv.  :meth:`Worker.wait` gives the outcome.

Errors stay what they were in-process: an ``OSError`` of the worker (disk full, the
folder gone) is raised again in the command as an ``OSError`` with the same errno and
text; anything else as :class:`FigureError`, naming the exception; a worker that dies
as :class:`FigureError` with its exit code.

Ctrl-C: the worker ignores SIGINT (a terminal sends it to both processes); the command
acts on it as before, and :meth:`Worker.close` then ends the worker with SIGTERM,
which the worker turns into ``SystemExit`` so that a figure being saved is removed
whole (``report._save``), as in-process.  SIGINT is blocked in the command while it
forks, so the worker starts with it blocked and ignores it before unblocking it: a
Ctrl-C at any instant of the worker's start-up is discarded there (and delivered to the
command once the fork is done).

The worker is forked only where that is safe and cheap: on a platform with ``fork``
and in a process with one thread (a fork of a threaded process can inherit a lock
held by another thread).  Elsewhere :func:`start` returns None and the command draws
the figures itself, as before.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from pathlib import Path

from . import report

#: the figures' files in the output folder, as :meth:`Worker.draw` writes them
FIGURES = ("trajectory.png", "controls.png")
#: seconds :meth:`Worker.close` waits for the worker to end after SIGTERM, then SIGKILL
_TERM_WAIT = 5.0


class FigureError(RuntimeError):
    """Drawing the figures failed (not an OSError): the message says how."""


def start() -> "Worker | None":
    """A worker process importing matplotlib from now on, or None where a fork is not
    safe here (see the module's notes): the caller then draws in-process."""
    if not hasattr(os, "fork") or threading.active_count() != 1:
        return None
    import multiprocessing
    try:
        ctx = multiprocessing.get_context("fork")
        ours, theirs = ctx.Pipe()
        process = ctx.Process(target=_serve, args=(theirs, ours), name="rendezvous-figures",
                              daemon=True)
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            process.start()         # the worker inherits SIGINT blocked
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)   # a Ctrl-C meanwhile: now
    except (OSError, ValueError):    # no fork here, out of processes: draw in-process
        return None
    theirs.close()
    return Worker(process, ours)


class Worker:
    """The parent's handle of the worker: one :meth:`draw`, then :meth:`wait`;
    :meth:`close` always (it ends the worker if still running)."""

    def __init__(self, process, conn) -> None:
        self._process = process
        self._conn = conn
        self._out_dir: Path | None = None
        self._reported = False      # the worker sent its outcome: it is ending by itself

    def draw(self, out_dir: Path, columns: dict, title: str, turn_rate_max_dps: float,
             accel_max_fps2: float) -> None:
        """Hand the worker the figures of ``columns`` to write into ``out_dir`` (returns
        at once; the columns it needs are copied over)."""
        plotted = {name: columns[name] for name in report.PLOTTED if name in columns}
        self._out_dir = Path(out_dir)
        try:
            self._conn.send((str(out_dir), plotted, title, turn_rate_max_dps,
                             accel_max_fps2))
        except (BrokenPipeError, ConnectionResetError, EOFError):
            pass            # the worker is gone: wait() says how it ended

    def wait(self) -> None:
        """Until the figures are written; raises ``OSError`` or :class:`FigureError`
        as drawing them in-process would have.  A Ctrl-C (``KeyboardInterrupt``) ends
        the wait, the worker is then left to :meth:`close`."""
        try:
            self._conn.poll(None)           # the outcome, or EOF if the worker died
            outcome = self._conn.recv()
        except (EOFError, OSError):
            self._process.join(_TERM_WAIT)
            raise FigureError(f"the figures' process ended before drawing them (exit code "
                              f"{self._process.exitcode})") from None
        self._reported = True
        if outcome is None:
            return
        kind, message, errno, strerror = outcome
        if kind == "OSError":
            raise OSError(errno, strerror or message)
        raise FigureError(f"{kind}: {message}")

    def close(self) -> None:
        """End the worker (SIGTERM, then SIGKILL after a few seconds) unless it ended;
        no half-written figure is left behind."""
        with contextlib.suppress(OSError):
            self._conn.close()
        process = self._process
        if self._reported:
            # It has sent its outcome and is only exiting: give it the time to do so, or
            # a SIGTERM would land in its interpreter's shutdown (exit code 143).
            process.join(_TERM_WAIT)
        if process.is_alive():
            process.terminate()
            process.join(_TERM_WAIT)
            if process.is_alive():
                process.kill()
                process.join()
                _remove_temporaries(self._out_dir)
        else:
            process.join()


def draw_figures(out_dir: Path, columns: dict, title: str, turn_rate_max_dps: float,
                 accel_max_fps2: float) -> None:
    """The two figures of :data:`FIGURES` into ``out_dir``, in this process (the worker's
    job, and the command's when it has no worker)."""
    report.plot_trajectory(out_dir / FIGURES[0], columns, title)
    report.plot_controls(out_dir / FIGURES[1], columns, title, turn_rate_max_dps,
                         accel_max_fps2)


def _remove_temporaries(out_dir: Path | None) -> None:
    """The temporary files of figures a killed worker was saving (``report._save``)."""
    if out_dir is None:
        return
    for name in FIGURES:
        for tmp in out_dir.glob(f".{name}.*.tmp"):
            with contextlib.suppress(OSError):
                tmp.unlink()


def _terminated(signum, frame) -> None:
    raise SystemExit(128 + signum)


def _warm_up() -> None:
    """The import of matplotlib (about 0.45 s of CPU here), paid while the run runs.
    (Drawing a small figure as well measured no cheaper first figure.)"""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401


def _serve(conn, parent_end) -> None:
    """The worker: import matplotlib, draw the one job, report how it went."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)    # the command decides on Ctrl-C;
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # one pending: discarded
    parent_end.close()          # so that a parent that dies gives EOF here
    signal.signal(signal.SIGTERM, _terminated)
    try:
        _warm_up()
    except Exception:       # noqa: BLE001 - the job's own import reports it
        pass
    try:
        job = conn.recv()
    except (EOFError, OSError):     # the command ended without figures
        return
    out_dir, columns, title, turn_rate_max_dps, accel_max_fps2 = job
    try:
        draw_figures(Path(out_dir), columns, title, turn_rate_max_dps, accel_max_fps2)
        outcome = None
    except Exception as exc:    # noqa: BLE001 - handed to the command, which reports it
        outcome = (type(exc).__name__ if not isinstance(exc, OSError) else "OSError",
                   str(exc), getattr(exc, "errno", None), getattr(exc, "strerror", None))
    with contextlib.suppress(OSError):
        conn.send(outcome)
