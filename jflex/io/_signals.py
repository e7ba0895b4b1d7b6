"""The signals that end a run: SIGINT (Ctrl-C), SIGTERM and SIGHUP each become an `Interrupted`
exception in the main thread, so every command stops the same way: the ``finally`` blocks run,
a checkpoint keeps the chunks and steps already saved (each saved file is whole, by its atomic
rename), and the CLI prints one line and exits 128 + the signal's number.

An interruption that arrives while Python runs a callback from C (inside JAX) can be swallowed
there ("Exception ignored in …"); `interrupts` keeps the signal, so the command's end still says
it was interrupted and exits 128 + n, and hides the swallowed exception's report.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time

SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP")) if s)


class Interrupted(KeyboardInterrupt):
    """A run ended by ``signum``; ``str()`` says what was kept."""

    def __init__(self, signum: int, kept: str = ""):
        super().__init__(kept)
        self.signum = signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_status(self) -> int:
        return 128 + self.signum

    def kept(self, what: str) -> "Interrupted":
        """The same interruption, now saying ``what`` was kept (for the CLI's one line)."""
        return Interrupted(self.signum, what)


def exit_status(e: KeyboardInterrupt) -> int:
    """128 + the signal's number (130 for a KeyboardInterrupt raised without a signal)."""
    return e.exit_status if isinstance(e, Interrupted) else 128 + signal.SIGINT


@contextlib.contextmanager
def interrupts():
    """Within, SIGINT, SIGTERM and SIGHUP raise `Interrupted`; yields the list of the signals
    received (in order), which stays filled when an exception was swallowed by a callback.
    Outside the main thread, nothing is installed."""
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def handler(signum, frame):
        received.append(signum)
        raise Interrupted(signum)

    def hook(unraisable):
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            previous_hook(unraisable)

    previous = {s: signal.signal(s, handler) for s in SIGNALS}
    previous_hook, sys.unraisablehook = sys.unraisablehook, hook
    try:
        yield received
    finally:
        sys.unraisablehook = previous_hook
        for s, h in previous.items():
            signal.signal(s, h)


@contextlib.contextmanager
def deferred():
    """Within, the three signals are received and dropped: the run is already stopping, and its
    cleanup is not itself interrupted. (A handler that does nothing, not a blocked mask: a
    process-directed signal is delivered to any thread that does not block it, JAX's included.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _dropped) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _dropped(signum, frame) -> None:
    """The handler of `deferred`: the signal is received and nothing else happens."""


# a waiting main thread looks at its signals this often (s)
SIGNAL_POLL_S = 0.1


def join_responsively(t: threading.Thread, timeout: float) -> None:
    """Wait up to ``timeout`` s for thread ``t``, in waits of `SIGNAL_POLL_S`: a signal that the
    kernel hands to another thread (any of JAX's) does not wake a main thread blocked in one
    long wait, and its Python handler runs only when the main thread next runs Python (a
    SIGTERM to a hand-started worker waiting for its peers once went unanswered for 300 s)."""
    deadline = time.monotonic() + timeout
    while t.is_alive():
        left = deadline - time.monotonic()
        if left <= 0:
            return
        t.join(min(SIGNAL_POLL_S, left))
