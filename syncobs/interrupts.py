"""Stopping long work cleanly: SIGTERM and SIGHUP (a closed terminal, a batch system's kill) are
turned into the same exception as Ctrl-C, so that the code that finishes a log or keeps a sweep's
rows runs for all three.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from dataclasses import dataclass
from typing import Iterator

__all__ = ["Interrupted", "StopRequest", "signals_interrupt", "deferred_signals", "signum_of"]


class Interrupted(KeyboardInterrupt):
    """Work stopped by a signal (SIGINT, SIGTERM, SIGHUP); ``signum`` is the signal's number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def signum_of(exc: BaseException) -> int:
    """The signal behind a :class:`KeyboardInterrupt` (SIGINT for a plain Ctrl-C)."""
    return exc.signum if isinstance(exc, Interrupted) else int(signal.SIGINT)


@contextlib.contextmanager
def signals_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise :class:`Interrupted` (in the main thread only;
    elsewhere signal handlers cannot be set and the block runs unchanged)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    names = [n for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n)]

    def handler(signum, frame):
        raise Interrupted(signum)

    previous = {n: signal.signal(getattr(signal, n), handler) for n in names}
    try:
        yield
    finally:
        for n, h in previous.items():
            signal.signal(getattr(signal, n), h)


_STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


@dataclass
class StopRequest:
    """A signal noted by :func:`deferred_signals`, acted on where stopping is safe."""

    signum: int = 0

    def check(self) -> None:
        """Raise :class:`Interrupted` if a signal has come."""
        if self.signum:
            raise Interrupted(self.signum)


@contextlib.contextmanager
def deferred_signals() -> Iterator[StopRequest]:
    """Within the block, SIGINT, SIGTERM and SIGHUP are noted, not raised: the block calls
    :meth:`StopRequest.check` between two units of work (two blocks of steps), so that a log is
    never left with half a block. A second signal raises at once (the way out of a block that
    never checks). Outside the main thread the block runs unchanged."""
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return

    def handler(signum, frame):
        if request.signum:
            raise Interrupted(signum)
        request.signum = signum

    names = [n for n in _STOP_SIGNALS if hasattr(signal, n)]
    previous = {n: signal.signal(getattr(signal, n), handler) for n in names}
    try:
        yield request
    finally:
        for n, h in previous.items():
            signal.signal(getattr(signal, n), h)
