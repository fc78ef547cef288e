"""Ctrl-C held back and raised only at chosen points (cosim.interrupts), with real
SIGINTs sent to this process."""

import os
import signal
import threading

import pytest

from cosim import interrupts


def sigint():
    os.kill(os.getpid(), signal.SIGINT)


@pytest.fixture(autouse=True)
def python_handler():
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    interrupts.clear()
    yield
    signal.signal(signal.SIGINT, previous)
    interrupts.clear()


def test_a_held_sigint_is_only_noted_until_check():
    with pytest.raises(KeyboardInterrupt):
        with interrupts.held():
            sigint()
            sum(range(10000))           # Python's handler would have raised here
            assert interrupts.pending()
            reached = True
            interrupts.check()
    assert reached and not interrupts.pending()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_sigint_still_noted_at_the_end_of_the_outermost_block_is_raised():
    with pytest.raises(KeyboardInterrupt):
        with interrupts.held():
            with interrupts.deferred():     # nested: the outer block decides
                sigint()
                sum(range(10000))
            assert interrupts.pending()
    assert not interrupts.pending()


def test_allowed_lets_ctrl_c_through_at_once_and_holds_it_again_after():
    with interrupts.held():
        with pytest.raises(KeyboardInterrupt):
            with interrupts.allowed():
                sigint()
                sum(range(10000))
                pytest.fail("not raised inside allowed()")
        sigint()
        sum(range(10000))
        assert interrupts.pending()
        interrupts.clear()


def test_outside_the_main_thread_or_with_sigint_ignored_nothing_changes():
    seen = []

    def worker():
        with interrupts.held():
            seen.append(signal.getsignal(signal.SIGINT))
    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen == [signal.default_int_handler]
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with interrupts.held():
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_after_finish_a_late_sigint_is_ignored_and_the_noted_one_reported():
    with interrupts.held():
        sigint()
        sum(range(10000))
        assert interrupts.finish() is True and not interrupts.pending()
        sigint()                        # ignored: the process would otherwise die
        sum(range(10000))
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert not interrupts.pending()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
