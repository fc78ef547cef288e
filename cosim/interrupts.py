"""Ctrl-C, raised only where it is safe.

Python raises ``KeyboardInterrupt`` at whatever bytecode runs when SIGINT arrives.
During a co-simulation that is often an FMU's own Python code (the project's FMUs run
in the host's interpreter), whose FMI call then fails: an interrupt would look like
an FMU failure, or leave an instance half stepped.  So while :func:`held` is active, a
SIGINT only notes itself, and :func:`check` raises ``KeyboardInterrupt`` at the
points chosen for it: between communication steps, between instances as they start,
between the phases of a command.  :func:`deferred` holds Ctrl-C back for a block
that must not be cut (a file, a cleanup) and raises at its end; :func:`allowed` lets
it through again for a block where an immediate ``KeyboardInterrupt`` is harmless
(drawing the figures, building FMUs in subprocesses).

All of it acts only in the main thread, and only while Python's own SIGINT handler
(or this module's) is installed: a process that ignores SIGINT, or a program with its
own handler, keeps its behaviour.
"""

from __future__ import annotations

import contextlib
import signal
import threading

#: SIGINTs noted and not yet acted on (read by :func:`check` and the master's loop).
PENDING: list = []


def _note(signum, frame) -> None:
    PENDING.append(signum)


def _ours() -> bool:
    return signal.getsignal(signal.SIGINT) is _note


def _can_hold() -> bool:
    return threading.current_thread() is threading.main_thread() and (
        _ours() or signal.getsignal(signal.SIGINT) is signal.default_int_handler)


def pending() -> bool:
    """A SIGINT was noted and not yet acted on."""
    return bool(PENDING)


def clear() -> None:
    """Forget the noted SIGINTs (once the interruption has been acted on)."""
    PENDING.clear()


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a SIGINT was noted (and forget it)."""
    if PENDING:
        PENDING.clear()
        raise KeyboardInterrupt


def hold() -> bool:
    """Install the noting handler for good (``rendezvous run`` does, for the whole
    command); True if it is installed now."""
    if not _can_hold():
        return False
    signal.signal(signal.SIGINT, _note)
    return True


def release() -> None:
    """Give SIGINT back to Python's handler (undo :func:`hold`), raising
    ``KeyboardInterrupt`` if one was noted."""
    if _ours():
        signal.signal(signal.SIGINT, signal.default_int_handler)
        check()


def finish() -> bool:
    """The command has decided how it ends: from here on SIGINT is ignored (Python's
    shutdown would otherwise give it back its default action, and a late Ctrl-C would
    kill the process after its outputs said otherwise).  True if one was noted before
    (and forgotten: the caller acts on it).  Only where :func:`hold` or :func:`held`
    installed the noting handler."""
    if _ours():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    noted = pending()
    clear()
    return noted


@contextlib.contextmanager
def held():
    """For the block, a SIGINT is only noted (:func:`check` raises it).  At the end of
    the outermost such block a SIGINT still noted is raised as ``KeyboardInterrupt``."""
    if _ours() or not _can_hold():
        yield
        return
    signal.signal(signal.SIGINT, _note)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    check()


#: Hold Ctrl-C back for a block that must not be cut; raised when the block ends (or
#: later, at the next :func:`check`, inside an outer :func:`held` block).
deferred = held


@contextlib.contextmanager
def allowed():
    """Inside a :func:`held` block: let Ctrl-C through as ``KeyboardInterrupt`` for
    this block (raised at once if one was noted before it)."""
    if not _ours():
        yield
        return
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        check()
        yield
    finally:
        signal.signal(signal.SIGINT, _note)
