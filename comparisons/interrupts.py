"""SIGINT and SIGTERM as exceptions, and the short sections they must not cut.

Python turns SIGINT into :class:`KeyboardInterrupt` but lets SIGTERM kill the
process on the spot, which would leave a temporary folder (and, between
the two renames of :func:`comparisons.output.atomic_folder`, no result at
all) behind.  :func:`handling` raises :class:`Interrupted`, a
``KeyboardInterrupt``, for both, so the ``finally`` and ``except
BaseException`` clean-ups run; :func:`deferred` holds a signal back until a
few renames are done.  The CLI exits with ``128 + signal``: 130 for SIGINT,
143 for SIGTERM.

Python runs the handler at the next bytecode, wherever that is, and some
places swallow what it raises: a ctypes callback (numba's JIT compiler calls
back into Python through llvmlite's object cache while it compiles, the
report's first section at about 6.6 s), a ``__del__``, a weakref callback.
Python reports those through :data:`sys.unraisablehook` and goes on, so the
interrupt was lost and the report ran to its end with exit 0.  The handler
therefore keeps every signal it raised until the interrupt leaves
:func:`handling`; :func:`check` raises a swallowed one again, and is called
where nothing swallows it (each cache event of a run, the end of a
:func:`deferred` block, before a result folder is swapped in, and the end of
:func:`handling`).  Inside :func:`handling` the unraisable hook stays silent
about a swallowed interrupt, which is raised again, not lost.
"""

from __future__ import annotations

import signal
import sys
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
#: The signals the handler raised whose interrupt is not yet handled (:func:`exit_code`) or out of :func:`handling`.
_raised: list[int] = []


def _handler(signum: int, frame) -> None:
    if _deferring:
        _pending.append(signum)
        return
    _raised.append(signum)
    raise Interrupted(signum)


def check() -> None:
    """Raise again an interrupt that the handler raised and something swallowed (module doc).

    Nothing happens while an interrupt is on its way up already (this is called from clean-ups).
    """
    if _raised and not isinstance(sys.exc_info()[1], KeyboardInterrupt):
        raise Interrupted(_raised[-1])


def _quiet_about_interrupts(hook):
    def unraisable(info) -> None:
        # Swallowed, but kept in ``_raised`` and raised again by check(): not worth a traceback.
        if not (_raised and isinstance(info.exc_value, KeyboardInterrupt)):
            hook(info)

    return unraisable


def silence_finalizers() -> None:
    """Drop what finalizers raise from here to the end of the process, which is exiting on an interrupt.

    An interrupt that cut a compilation short can leave llvmlite objects whose ``__del__`` fails
    when they are collected at exit, after :func:`handling` has ended: their "Exception ignored"
    tracebacks would follow the CLI's one-line message (seen once, at 0.6 s into a report).  The
    CLI calls this once it has reported the interrupt, unless ``--debug`` asks for everything.
    """
    sys.unraisablehook = lambda info: None


def exit_code(error: BaseException) -> int:
    """128 + the signal number (130 for a plain ``KeyboardInterrupt``); the interrupt is then handled,
    and :func:`check` forgets it."""
    _raised.clear()
    return 128 + getattr(error, "signum", signal.SIGINT)


@contextmanager
def handling() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into :class:`Interrupted` in this block (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in SIGNALS}
    hook, sys.unraisablehook = sys.unraisablehook, _quiet_about_interrupts(sys.unraisablehook)
    try:
        yield
        check()  # the block ended although an interrupt was raised in it
    except Exception as error:
        # An interrupt raised and not handled, and another error on its way out: the interrupt
        # turned into it (a C extension's init turns whatever it raises into ImportError, as
        # scipy.optimize's HiGHS module did when SIGINT came during the CLI's imports).
        if _raised:
            raise Interrupted(_raised[-1]) from error
        raise
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        sys.unraisablehook = hook
        _raised.clear()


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
    check()
