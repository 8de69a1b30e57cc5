"""SIGINT and SIGTERM as exceptions, and the short sections they must not cut.

Python turns SIGINT into :class:`KeyboardInterrupt` but lets SIGTERM kill the
process on the spot, which would leave a temporary folder (and, between
the two renames of :func:`comparisons.output.atomic_folder`, no result at
all) behind.  :func:`handling` raises :class:`Interrupted`, a
``KeyboardInterrupt``, for both, so the ``finally`` and ``except
BaseException`` clean-ups run; :func:`deferred` holds a signal back until a
few renames are done.  The CLI exits with ``128 + signal``: 130 for SIGINT,
143 for SIGTERM.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_deferring = 0
_pending: list[int] = []


def _handler(signum: int, frame) -> None:
    if _deferring:
        _pending.append(signum)
        return
    raise Interrupted(signum)


def exit_code(error: BaseException) -> int:
    """128 + the signal number (130 for a plain ``KeyboardInterrupt``)."""
    return 128 + getattr(error, "signum", signal.SIGINT)


@contextmanager
def handling() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into :class:`Interrupted` in this block (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back in this block; an arrival is raised when it ends.

    Python runs signal handlers in the main thread, between bytecodes, so a
    flag suffices (a thread's signal mask would not: another thread may
    receive the signal).  Outside :func:`handling` a SIGINT still interrupts.
    """
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
    if not _deferring and _pending:
        signum = _pending[0]
        _pending.clear()
        raise Interrupted(signum)
