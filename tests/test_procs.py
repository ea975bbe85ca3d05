"""dirac.runtime.procs.TermGuard: SIGTERM as an exception a launch's
``finally`` sees, deferred while that cleanup runs, and the old handler back."""

from __future__ import annotations

import os
import signal
import threading

import pytest

from dirac.runtime.procs import TermGuard


def _term() -> None:
    os.kill(os.getpid(), signal.SIGTERM)  # (delivered to the main thread before kill returns)


def test_sigterm_raises_and_the_old_handler_returns():
    before = signal.getsignal(signal.SIGTERM)
    cleaned = []
    with pytest.raises(KeyboardInterrupt):
        with TermGuard() as guard:
            try:
                _term()
                cleaned.append("not reached")
            finally:
                guard.cleaning = True
                cleaned.append("cleaned")
    assert cleaned == ["cleaned"]
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_sigterm_during_cleanup_waits_for_it():
    steps = []
    with pytest.raises(KeyboardInterrupt, match="cleanup"):
        with TermGuard() as guard:
            guard.cleaning = True
            _term()  # (mid-cleanup: not raised here)
            steps.append("cleanup went on")
    assert steps == ["cleanup went on"]


def test_no_sigterm_nothing_raised():
    with TermGuard() as guard:
        guard.cleaning = True
    assert not guard.pending


def test_off_the_main_thread_the_guard_sets_nothing():
    before, seen = signal.getsignal(signal.SIGTERM), []

    def body():
        with TermGuard():
            seen.append(signal.getsignal(signal.SIGTERM))

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert seen == [before]
